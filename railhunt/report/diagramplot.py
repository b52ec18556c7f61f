"""The bifurcation diagram drawn (``python -m railhunt.bifurcation --plot`` and the
figures report's nonlinear page): the equilibrium branch and the limit-cycle branches of
a :class:`railhunt.nonlinear.diagram.Diagram`."""

from __future__ import annotations

import math

import numpy as np

from railhunt.model.params import KMH
from railhunt.nonlinear import cycles
from railhunt.nonlinear.diagram import LEADING, Diagram
from railhunt.report import plotting
from railhunt.wheelrail import vehicle


def plot(d: Diagram, path) -> None:
    """The diagram: y_w11 of the equilibrium (solid where stable, dashed where not) and
    the extremes of y_w11 over each cycle (filled markers stable, open unstable, crosses
    undecided), folds and Hopf points marked, the flange clearance drawn, and the ramp's
    speed if set; over the whole speed range and, below, around the cycles."""
    speeds = [p.V / KMH for br in d.branches for p in br.points]
    zoom = None
    if speeds:
        lo, hi = min(speeds), max(speeds)
        pad = max(2.0, 0.1 * (hi - lo))
        zoom = (max(d.speed_range[0], lo - pad), min(d.speed_range[1], hi + pad))
    fig, axes = plotting.subplots(2 if zoom else 1, 1, figsize=(7.5, 8.5 if zoom else 5),
                                  squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        _draw(ax, d, labels=i == len(axes) - 1)
        ax.set_xlim(*(d.speed_range if i == 0 else zoom))
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel(f"{LEADING} (mm)")
    nl = d.nonlinear_vcr_kmh
    axes[0, 0].set_title(f"{d.k.dof}-DOF {d.k.creep}{d.params.friction_text()}, {d.contact} "
                         "contact: eigenvalue Vcr "
                         f"{d.eigenvalue_vcr_kmh or math.nan:.1f} km/h, nonlinear Vcr "
                         + ("not found" if nl is None else f"{nl:.1f} km/h"), fontsize=9)
    plotting.legend_below(axes[-1, 0])
    fig.tight_layout()
    plotting.save(fig, path)


def _draw(ax, d: Diagram, labels: bool) -> None:
    """One panel of :func:`plot` (legend labels only where ``labels``)."""
    def lab(text):
        return text if labels else None
    sp = np.array([e.speed_kmh for e in d.equilibria])
    y = np.array([e.y for e in d.equilibria]) * 1e3
    st = np.array([e.stable for e in d.equilibria])
    # with flange contact an equilibrium beyond the clearance is inside the model
    inside = np.array([d.contact != "tread" or "flange" not in e.flags
                       for e in d.equilibria])
    if len(sp):
        # each step between neighbours drawn whole, so the line has no gap where the
        # stability changes: solid where both ends are stable, grey where either is
        # outside the model
        out = ~inside[:-1] | ~inside[1:]
        solid = st[:-1] & st[1:] & ~out
        for mask, style, kwargs, text in (
                (solid, "-", {"color": "k", "lw": 1.6}, "equilibrium, stable"),
                (~solid & ~out, "--", {"color": "k", "lw": 1.2}, "equilibrium, unstable"),
                (out, "-", {"color": "0.7", "lw": 1.2},
                 "equilibrium beyond the flange clearance (outside the model)")):
            if mask.any():
                ax.plot(*_segments(sp, y, mask), style, label=lab(text), **kwargs)
    extremes = [0.0]
    fold_labelled = False
    idx = d.k.state_names.index(LEADING)
    for bi, br in enumerate(d.branches):
        pts = [p for p in br.points if p.special in ("", cycles.FOLD)]
        if not pts:
            continue
        V = np.array([p.V / KMH for p in pts])
        ext = np.array([(p.orbit.sample()[:, idx].max(), p.orbit.sample()[:, idx].min())
                        for p in pts]) * 1e3
        extremes.append(float(np.max(np.abs(ext))))
        sure = np.array([p.reliable for p in pts])
        stab = np.array([p.stable for p in pts]) & sure
        color = f"C{bi % 10}"
        for col in (0, 1):
            ax.plot(V, ext[:, col], "-", color=color, lw=0.8)
            for mask, word, mark, mfc in ((stab, "stable", "o", color),
                                          (~stab & sure, "unstable", "o", "none"),
                                          (~sure, "undecided", "x", color)):
                if mask.any():
                    ax.plot(V[mask], ext[mask, col], mark, color=color, mfc=mfc, ms=3.5,
                            label=lab(f"cycles of branch {bi + 1}, {word}") if col == 0
                            else None)
        for p in br.of_kind(cycles.FOLD):
            e = p.orbit.sample()[:, idx] * 1e3
            ax.plot([p.V / KMH] * 2, [e.max(), e.min()], "r*", ms=9,
                    label=None if fold_labelled else lab("fold"))
            fold_labelled = True
    for i, c in enumerate(d.hopf):
        yh = float(c.point.x[idx]) * 1e3
        ax.plot(c.speed_kmh, yh, "s", color="m", ms=6, label=lab("Hopf point") if i == 0 else None)
    edge, edge_label = vehicle.lateral_edge(d.params, d.contact)
    top = 1.15 * max(1.5e3 * edge, max(extremes), float(np.max(np.abs(y))) if len(y) else 0)
    ax.set_ylim(-top, top)
    for sgn in (1, -1):
        ax.axhline(sgn * edge * 1e3, color="0.5", lw=1, ls=":",
                   label=lab(edge_label) if sgn > 0 else None)
    if d.ramp and d.ramp.get("speed_kmh") is not None:
        ax.axvline(d.ramp["speed_kmh"], color="C3", lw=1, ls="-.", label=lab("ramp"))


def _segments(x: np.ndarray, y: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The steps ``i -> i + 1`` of the polyline ``(x, y)`` where ``mask[i]``, as one line
    broken by NaN between steps (consecutive steps join)."""
    xs, ys = [], []
    for i in np.flatnonzero(mask):
        if xs and xs[-1] == x[i]:
            xs.append(x[i + 1])
            ys.append(y[i + 1])
        else:
            xs += [np.nan, x[i], x[i + 1]]
            ys += [np.nan, y[i], y[i + 1]]
    return np.array(xs[1:] if xs else [], dtype=float), np.array(ys[1:] if ys else [],
                                                                 dtype=float)

