"""Plots of the modes against speed (``python -m railhunt.modes --plot``, ``--shape``).

Each function takes a :class:`railhunt.modes.ModesResult`. Every plot shows each
conjugate pair once (where its imaginary part is not negative). The least damped
modes over the range (:data:`HIGHLIGHT` of them) are drawn in colour and labelled;
the others are grey.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from railhunt.linear.analysis import body_of
from railhunt.report.plotting import save, subplots

HIGHLIGHT = 6  # modes drawn in colour and named in the legends
GREY = "0.75"
ZETA_WINDOW = 0.6  # the root locus shows every eigenvalue with a damping ratio up to this


def highlighted(result, count: int = HIGHLIGHT) -> list[int]:
    """The ``count`` modes (one per conjugate pair) whose smallest damping ratio over
    the range is lowest."""
    zeta = np.where(result.upper(), result.damping_ratio(), np.inf)
    least = zeta.min(axis=0)
    order = [int(j) for j in np.argsort(least, kind="stable") if np.isfinite(least[j])]
    return order[:count]


def _label(result, j: int) -> str:
    return f"{j + 1}: {result.mode_name(j)}"


def _lines(ax, result, values: np.ndarray, hot: list[int]) -> None:
    """One line per mode, drawn where it represents its conjugate pair."""
    y = np.where(result.upper(), values, np.nan)
    for j in range(result.n_modes):
        if j not in hot:
            ax.plot(result.speeds, y[:, j], color=GREY, lw=0.7, zorder=1)
    colours = _colours(len(hot))
    for c, j in zip(colours, hot):
        ax.plot(result.speeds, y[:, j], color=c, lw=1.8, label=_label(result, j), zorder=3)


def _colours(n: int):
    import matplotlib
    return [matplotlib.colormaps["tab10"](i % 10) for i in range(n)]


def _legend_below(fig, ax, handles=None, title: str = "least damped modes") -> None:
    """Lay the figure out with the legend below the axes, where it hides no curve."""
    handles = ax.get_legend_handles_labels()[0] if handles is None else handles
    rows = len(handles) + 1.2
    fig.set_figheight(fig.get_figheight() + 0.17 * rows)
    fig.tight_layout(rect=(0, 0.16 * rows / fig.get_figheight(), 1, 1))
    fig.legend(handles=handles, fontsize=7, loc="lower left", bbox_to_anchor=(0.06, 0.0),
               ncol=1, frameon=False, title=title, title_fontsize=7, alignment="left")


def _title(result) -> str:
    v = result.params.values
    return (f"{result.dof}-DOF, {result.creep} creep{result.params.friction_text()}, "
            f"R = {v['R']:g} m")


def _finish(ax, result, ylabel: str) -> None:
    ax.set_xlabel("speed V (km/h)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(result.speeds[0], result.speeds[-1])
    ax.grid(alpha=0.3)


def frequency(path: Path, result) -> None:
    """Damped natural frequency |Im| / 2 pi of every mode against speed."""
    fig, ax = subplots(figsize=(8, 5))
    hot = highlighted(result)
    _lines(ax, result, result.frequency_hz(), hot)
    _finish(ax, result, "frequency (Hz)")
    ax.set_ylim(bottom=0.0)
    ax.set_title(f"{_title(result)}: frequency of every mode (grey: better damped)", fontsize=10)
    _legend_below(fig, ax)
    save(fig, path)


def _unstable(ax, result) -> None:
    hi = float(result.speeds[-1])
    for k, (a, b) in enumerate(result.unstable_intervals()):
        ax.axvspan(a, hi if b is None else b, color="tab:red", alpha=0.12, lw=0,
                   label="unstable" if k == 0 else None, zorder=0)


def damping(path: Path, result) -> None:
    """Damping ratio of every mode against speed, the unstable region shaded and every
    crossing of the imaginary axis marked."""
    fig, ax = subplots(figsize=(8, 5))
    hot = highlighted(result)
    zeta = result.damping_ratio()
    _unstable(ax, result)
    _lines(ax, result, zeta, hot)
    ax.axhline(0.0, color="k", lw=0.8)
    shown = np.where(result.upper(), zeta, np.nan)[:, hot]
    top = min(1.02, max(0.3, float(np.nanmax(shown)) * 1.1))
    bottom = min(-0.02, float(np.nanmin(shown)) * 1.1)
    ax.set_ylim(bottom, top)
    last, level = -np.inf, 0
    width = float(result.speeds[-1] - result.speeds[0])
    for c in result.crossings():
        up = c["becomes"] == "unstable"
        v = c["speed_kmh"]
        level = level + 1 if v - last < 0.03 * width else 0  # stagger close labels
        last = v
        ax.axvline(v, color="tab:red" if up else "tab:green", ls="--", lw=0.9)
        ax.annotate(f"{v:.1f}", (v, top), xytext=(2, -4 - 34 * (level % 3)),
                    textcoords="offset points", fontsize=7, rotation=90, va="top",
                    color="tab:red" if up else "tab:green")
    _finish(ax, result, "damping ratio  -Re / |lambda|")
    ax.set_title(f"{_title(result)}: damping ratio; dashed: a mode becomes unstable (red) "
                 "or stable (green)", fontsize=9)
    _legend_below(fig, ax)
    save(fig, path)


def root_locus(path: Path, result) -> None:
    """Imaginary against real part of every eigenvalue, the speed as colour; lines of
    constant damping ratio dotted. The window holds every eigenvalue with a damping
    ratio up to :data:`ZETA_WINDOW`; how many modes reach beyond it is said."""
    hot = highlighted(result)
    fig, ax = subplots(figsize=(8.5, 6.2))
    lam = result.eigenvalues
    up = result.upper()
    zeta = result.damping_ratio()
    speeds = np.broadcast_to(result.speeds[:, None], lam.shape)
    light = up & (zeta <= ZETA_WINDOW)
    left = 1.1 * float(min(lam.real[light].min(initial=-1.0), -1.0))
    right = max(0.0, float(lam.real.max())) - 0.05 * left
    inside = up & (lam.real >= left)
    top = float(lam.imag[inside].max(initial=1.0)) * 1.08
    sc = ax.scatter(lam.real[inside], lam.imag[inside], c=speeds[inside], s=3,
                    cmap="viridis", zorder=2)
    fig.colorbar(sc, ax=ax, label="speed V (km/h)")
    handles = []
    for n, (c, j) in enumerate(zip(_colours(len(hot)), hot)):
        k = int(np.argmin(np.where(up[:, j], zeta[:, j], np.inf)))  # least damped point
        handles.append(ax.scatter([lam[k, j].real], [lam[k, j].imag], s=40, marker="o",
                                  facecolor="none", edgecolor=c, lw=1.5, zorder=4,
                                  label=f"{_label(result, j)} ({result.speeds[k]:g} km/h)"))
        ax.annotate(f"{j + 1}", (lam[k, j].real, lam[k, j].imag), fontsize=8, color=c,
                    xytext=(5, 3 if n % 2 == 0 else -10), textcoords="offset points", zorder=4)
    for z in (0.1, 0.2, 0.4):
        slope = np.sqrt(1 - z * z) / z  # Im = slope * (-Re) on the ray of ratio z
        x_end = max(left, -top / slope)
        ax.plot([0.0, x_end], [0.0, -x_end * slope], color="0.55", ls=":", lw=0.8, zorder=1)
        ax.annotate(f"zeta {z:g}", (x_end, -x_end * slope), fontsize=7, color="0.35",
                    ha="left", va="top", xytext=(2, -2), textcoords="offset points")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlim(left, right)
    ax.set_ylim(0.0, top)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    hidden = int(np.sum(np.any(up & (lam.real < left), axis=0)))
    ax.set_title(f"{_title(result)}: root locus, upper half plane" + (
        f"\n({hidden} modes reach real parts below {left:.0f} 1/s: not shown)" if hidden else ""),
        fontsize=9)
    ax.grid(alpha=0.3)
    _legend_below(fig, ax, handles, "least damped modes (circle: where each is least damped)")
    save(fig, path)


def shape(path: Path, result, table: dict) -> None:
    """Amplitude (mass-weighted, largest 1) and phase of each coordinate for the least
    damped modes at one speed, bars grouped by body."""
    modes = table["modes"]
    groups = _groups(list(result.coords))
    coords = [c for _, members in groups for c in members]
    x = np.arange(len(coords)) + np.repeat(np.arange(len(groups)), [len(g[1]) for g in groups])
    fig, axes = subplots(len(modes), 2, figsize=(11, 2.1 * len(modes) + 0.8), squeeze=False,
                         sharex=True)
    colours = {body: c for (body, _), c in zip(groups, _colours(len(groups)))}
    bar_colours = [colours[body_of(c)] for c in coords]
    for row, m in zip(axes, modes):
        amp = np.array([m["amplitude"][c] for c in coords])
        phase = np.array([m["phase_deg"][c] for c in coords])
        phase = np.where(amp >= 0.01, phase, 0.0)  # the phase of a tiny component is noise
        row[0].bar(x, amp, color=bar_colours)
        row[0].set_ylim(0, 1.05)
        row[0].set_ylabel("amplitude", fontsize=8)
        row[0].set_title(f"mode {m['mode_id']}: {m['name']}, {m['frequency_hz']:.3f} Hz, "
                         f"zeta {m['damping_ratio']:.4f}", fontsize=9, loc="left")
        row[1].bar(x, phase, color=bar_colours, width=0.5)
        shown = amp >= 0.01
        row[1].scatter(x[shown], phase[shown], c=np.array(bar_colours, dtype=object)[shown].tolist(),
                       s=12, zorder=3)
        row[1].set_ylim(-190, 190)
        row[1].set_yticks([-180, -90, 0, 90, 180])
        row[1].set_ylabel("phase (deg)", fontsize=8)
        row[1].axhline(0.0, color="k", lw=0.6)
        for ax in row:
            ax.grid(axis="y", alpha=0.3)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xticks(x)
        ax.set_xticklabels(coords, rotation=90, fontsize=7)
    handles = [_patch(colours[body]) for body, _ in groups]
    fig.suptitle(f"{_title(result)}: the {len(modes)} least damped modes at "
                 f"{table['speed_kmh']:g} km/h\namplitude weighted by the square root of "
                 "mass or inertia (largest 1); phase against the largest",
                 fontsize=9, x=0.01, y=0.995, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.955))
    fig.legend(handles, [body for body, _ in groups], loc="upper right", ncol=len(groups),
               fontsize=8, bbox_to_anchor=(1.0, 0.975), frameon=False)
    save(fig, path)


def _groups(coords: list[str]) -> list[tuple[str, list[str]]]:
    """The coordinates by body (bogie 1 with its wheelsets, bogie 2, car body)."""
    out: dict[str, list[str]] = {}
    for c in coords:
        out.setdefault(body_of(c), []).append(c)
    return list(out.items())


def _patch(colour):
    from matplotlib.patches import Patch
    return Patch(color=colour)
