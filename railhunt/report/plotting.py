"""Plots: matplotlib on the Agg backend, written atomically, and what every plot
shares: curve styles that keep a curve drawn on another visible (its own marker and
dashes, markers and lines that shrink with each curve drawn), legends under the axes
(never on the data), and a title that names the case. Critical-speed curves are drawn
by :mod:`railhunt.report.vcrplot`; which curves coincide is decided by :mod:`railhunt.report.coincide`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

MARKERS = ("o", "s", "D", "p", "h", "8", "d", "H", "P", "<", ">", "v")
DASHES = ((6, 2.5), (3, 1.5), (1.2, 1.2), (8, 2, 2, 2))


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots`` on the non-interactive Agg backend."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt.subplots(*args, **kwargs)


def save(fig, path: Path, dpi: int = 120) -> None:
    """Write ``fig`` to ``path`` through a temporary file, then close it."""
    import matplotlib.pyplot as plt
    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    try:
        fig.savefig(tmp, dpi=dpi)
    except BaseException:
        tmp.unlink(missing_ok=True)  # an interruption leaves no half-written figure
        raise
    finally:
        plt.close(fig)
    os.replace(tmp, path)

def style(i: int) -> dict:
    """The i-th curve of a panel: its own marker, and markers and lines that shrink
    with i, so that a later curve drawn on an earlier one leaves it visible."""
    return {"marker": MARKERS[i % len(MARKERS)], "ms": max(3.5, 8.5 - 1.1 * i),
            "lw": max(0.9, 2.7 - 0.4 * i), "dashes": DASHES[i % len(DASHES)],
            "zorder": 2 + 0.1 * i}

def short(v: float, digits: int = 3) -> str:
    """A number in ``digits`` figures, exponents without '+' or leading zeros (1.26e5)."""
    text = f"{v:.{digits}g}"
    mant, e, exp = text.partition("e")
    return f"{mant}e{int(exp)}" if e else text

def legend_below(ax, handles=None, ncol: int = 2, **kwargs) -> None:
    """The axes' legend under its x label, outside the data (one column when the
    labels are long; labels wrapped at about 60 characters)."""
    import textwrap
    kwargs = {"fontsize": 7, "frameon": False, **kwargs}
    if handles is None:
        handles = ax.get_legend_handles_labels()[0]
    labels = [textwrap.fill(h.get_label(), 60, subsequent_indent="  ") for h in handles]
    if any(len(h.get_label()) > 45 for h in handles):
        ncol = 1
    ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.14),
              ncol=max(1, min(ncol, len(labels))), **kwargs)

def max_real_figure(series, title: str = ""):
    """The largest real part of the eigenvalues against speed (Fig. 4, ``scan``).

    Args:
        series: ``(label, speeds, max real parts (NaN: no equilibrium), dashed)``.
    """
    fig, ax = subplots(figsize=(7.8, 5.6), layout="constrained")
    gaps = False
    for i, (label, xs, ys, dashed) in enumerate(series):
        st = style(i)
        ys = np.asarray(ys, dtype=float)
        gaps = gaps or bool(np.isnan(ys).any())
        line, = ax.plot(xs, ys, ls="--" if dashed else "-", lw=st["lw"],
                        zorder=st["zorder"], label=label)
        if dashed:
            line.set_dashes(st["dashes"])
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("speed V (km/h)")
    ax.set_ylabel("max real part of eigenvalues (1/s)")
    ax.set_title(title + ("\n(gaps: no equilibrium at those speeds)" if gaps else ""),
                 fontsize=8)
    ax.grid(alpha=0.3)
    legend_below(ax, ncol=3)
    return fig

# --- the case ---------------------------------------------------------------------

def case_title(models, equations: str | None, values: dict | None,
               varied=(), phise_at_inf: float | None = None) -> str:
    """Which case a plot shows: models, the friction preset, equations, track, and every
    parameter that is not at its default (``values``: all parameter values, and the
    preset as ``"friction"`` if they hold it, as ``Parameters.as_dict`` gives them;
    ``varied``: names on an axis; ``phise_at_inf``: where R is varied to inf, the
    superelevation there, 0 unless set).
    """
    from railhunt.model.params import friction_text
    parts = [", ".join(models) + friction_text((values or {}).get("friction"))]
    if equations:
        parts.append(f"{equations} equations")
    if values is None:
        return "; ".join(parts)
    from railhunt.model.params import table
    info = table()
    vals = {k: float(v) for k, v in values.items() if k in info}
    R, phise = vals.get("R", info["R"].default), vals.get("phise", info["phise"].default)
    if "R" not in varied and "phise" not in varied and math.isinf(R) and phise == 0.0:
        parts.append("tangent track")
    else:
        cant = f"phise = {short(phise, 6)} rad"
        if "R" in varied and phise_at_inf is not None and phise_at_inf != phise:
            cant += f" ({short(phise_at_inf, 6)} at R = inf: tangent track)"
        parts.append(", ".join(t for n, t in (("R", f"R = {short(R, 6)} m"), ("phise", cant))
                               if n not in varied))
    others = [f"{n} = {short(v, 6)}" + ("" if info[n].unit == "-" else f" {info[n].unit}")
              for n, v in vals.items()
              if n not in ("R", "phise", *varied) and v != info[n].default]
    title = "; ".join(p for p in parts if p)
    return title + ("\nset: " + ", ".join(others) if others else "")


def label_with_unit(name: str) -> str:
    from railhunt.model.params import table
    unit = table()[name].unit
    return name if unit == "-" else f"{name} ({unit})"
