"""Critical-speed curves: every point drawn, whatever it says.

At Vcr where the rightmost eigenvalue crosses; hollow, on a dotted line at the top of
the speed range, where nothing crosses ("stable to 700 km/h"); as a star at the speed
where the equilibrium branch ends before any crossing; at an infinite parameter value
(``R = inf``) in a slot beyond the finite axis, past a dotted line, with an ``inf``
tick. A point that cannot be drawn (its equilibrium failed) is listed in the figure's
key and returned, so that the command prints it. Coinciding curves are drawn nested
(:func:`railhunt.report.plotting.style`) and named in the legend (:mod:`railhunt.report.coincide`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from railhunt.report.coincide import (
    coincidence_labels,
    coinciding_groups,
    describe_range,
)
from railhunt.report.plotting import (
    label_with_unit,
    legend_below,
    short,
    style,
    subplots,
)

# the marks that say what a point is, beyond its Vcr: key -> (marker, legend text)
MARKS = {
    "car_body": ("x", "first instability is a car-body mode"),
    "flagged": ("^", "flange or saturation flag at Vcr"),
    "stable": ("o", "hollow, on the dotted line: stable to {top:g} km/h (no crossing)"),
    "lost": ("*", "equilibrium lost at this speed, before any crossing"),
    "below": ("$\u2193$", "already unstable at {low:g} km/h, the lower end of the range"),
}

# --- points and curves ------------------------------------------------------------

@dataclass(frozen=True)
class VcrPoint:
    """One point of a critical-speed curve, as a plot needs it.

    Attributes:
        x: the varied parameter's value (may be infinite: ``R = inf``).
        vcr_kmh: the critical speed, or None when nothing crosses.
        status: ``unstable``, ``unstable-below-range``, ``stable``, ``no-equilibrium``,
            ``failed`` or another status of the search.
        car_body, flagged: the first instability is a car-body mode; a flange or
            saturation flag at Vcr.
        lost_kmh: where the equilibrium branch ends, if it does.
        reason: why the point failed, if it did.
    """

    x: float
    vcr_kmh: float | None
    status: str
    car_body: bool = False
    flagged: bool = False
    lost_kmh: float | None = None
    reason: str = ""

    def mark(self) -> str | None:
        """The key of MARKS that says where this point is drawn, or None for Vcr."""
        if self.vcr_kmh is not None:
            return "below" if self.status == "unstable-below-range" else None
        if self.lost_kmh is not None:
            return "lost"
        return "stable" if self.status == "stable" else "undrawable"

    def drawn_kmh(self, top: float) -> float | None:
        """The speed at which the point is drawn (None: it cannot be)."""
        mark = self.mark()
        if mark in (None, "below"):
            return self.vcr_kmh
        return {"lost": self.lost_kmh, "stable": top}.get(mark)


@dataclass
class VcrCurve:
    """A curve of critical speeds: solid for linear creep, dashed for nonlinear."""

    label: str
    points: list[VcrPoint]
    dashed: bool = False
    color: object = None
    key: tuple = ()  # extra key of the points (the second parameter of a sweep)


@dataclass
class Notes:
    """What a figure's key must explain: the speed range, the marks used, the points
    not drawn."""

    top: float = 700.0
    low: float = 10.0
    xname: str = "x"
    marks: set = field(default_factory=set)
    not_drawn: list = field(default_factory=list)

    def lines(self) -> list[str]:
        return [f"not drawn: {t}" for t in self.not_drawn]

# --- the x axis ---------------------------------------------------------------------

def _evenly_spaced(values: np.ndarray) -> bool:
    if len(values) < 3:
        return True
    d = np.diff(np.sort(values))
    return bool(np.allclose(d, d[0], rtol=1e-3, atol=0.0))


def spans_decade(values) -> bool:
    """Positive finite values whose largest is at least ten times their smallest."""
    v = np.array([x for x in values if math.isfinite(x)], dtype=float)
    return len(v) > 1 and bool(np.all(v > 0)) and v.max() >= 10 * v.min()


class XScale:
    """Where each value of a parameter is drawn, infinite values included.

    The axis is logarithmic when asked, or (``log=None``) when the values are positive,
    span a decade or more and are not evenly spaced. ``+inf`` is drawn in a slot right
    of the finite values, ``-inf`` left of them, each past a dotted line.
    """

    def __init__(self, values, log: bool | None = None):
        values = [float(v) for v in values]
        finite = np.array(sorted({v for v in values if math.isfinite(v)}), dtype=float)
        if log is None:
            log = spans_decade(finite) and not _evenly_spaced(finite)
        self.log = bool(log and len(finite) and np.all(finite > 0))
        self.slots: dict[float, float] = {}
        self.empty = len(finite) == 0
        if self.empty:
            self.lo = self.hi = 0.0
            self.slots = {math.inf: 1.0, -math.inf: -1.0}
            return
        self.lo, self.hi = float(finite[0]), float(finite[-1])
        if self.log:
            ratio = max(self.hi / self.lo, 4.0) ** 0.15
            self.slots = {math.inf: self.hi * ratio, -math.inf: self.lo / ratio}
        else:
            gap = 0.15 * (self.hi - self.lo) or max(1.0, abs(self.hi)) * 0.5
            self.slots = {math.inf: self.hi + gap, -math.inf: self.lo - gap}

    def pos(self, x: float) -> float:
        return self.slots[x] if math.isinf(x) else x

    def apply(self, ax, label: str, used: set[float], name: str = "") -> None:
        """Scale, the dotted line before each slot of the infinite values in ``used``,
        and the x label, which says what the slots hold."""
        if self.log:
            ax.set_xscale("log")
        where, slots = [], sorted(used)
        for inf in slots:
            text = ("inf" if inf > 0 else "-inf") if not name else \
                f"{name} = {'inf' if inf > 0 else '-inf'}"
            if self.empty:
                where.append(text)
                continue
            ax.axvline(self.separator(inf), color="0.5", ls=":", lw=1.0)
            where.append(f"{'right' if inf > 0 else 'left'} of the dotted line: {text}")
        if self.empty and slots:
            ax.set_xticks([self.slots[v] for v in slots], where)
        elif slots:
            self._slot_ticks(ax, slots)
        ax.set_xlabel(label + (f"   [{'; '.join(where)}]" if where and not self.empty else ""))

    def separator(self, inf: float) -> float:
        """Where the dotted line before the slot of ``inf`` (+inf or -inf) is drawn."""
        pos, edge = self.slots[inf], (self.hi if inf > 0 else self.lo)
        return math.sqrt(pos * edge) if self.log else (pos + edge) / 2

    def _slot_ticks(self, ax, slots) -> None:
        """Ticks of the finite axis only between the dotted lines, and a tick labelled
        ``inf`` (``-inf``) at each slot."""
        from matplotlib.ticker import FixedLocator, FuncFormatter
        left, right = ax.get_xlim()
        ax.set_xlim(left, right)  # freeze the limits before fixing the ticks
        lo = self.separator(-math.inf) if -math.inf in slots else -math.inf
        hi = self.separator(math.inf) if math.inf in slots else math.inf

        def keep(ticks):
            return [t for t in ticks if lo < t < hi and left <= t <= right]
        major = keep(ax.xaxis.get_major_locator()())
        minor = keep(ax.xaxis.get_minor_locator()())
        at = {self.slots[v]: ("inf" if v > 0 else "-inf") for v in slots}
        ax.xaxis.set_major_locator(FixedLocator(major))
        ax.xaxis.set_minor_locator(FixedLocator(minor + list(at)))
        ax.xaxis.set_minor_formatter(FuncFormatter(
            lambda v, pos: next((t for x, t in at.items() if math.isclose(v, x)), "")))


def infinite_used(curves: list[VcrCurve]) -> set[float]:
    return {p.x for c in curves for p in c.points if math.isinf(p.x)}

# --- drawing ------------------------------------------------------------------------

def draw_vcr(ax, curves: list[VcrCurve], xscale: XScale, notes: Notes,
             styles: list[dict] | None = None) -> set[str]:
    """Draw each curve with every point it has; return the keys of MARKS used."""
    styles = styles or [style(i) for i in range(len(curves))]
    used = set()
    for c, st in zip(curves, styles):
        xs = np.array([xscale.pos(p.x) for p in c.points], dtype=float)
        line_x, line_y = [], []  # in order along the axis, broken before a slot
        prev = 0  # the point drawn last (read only once one is)
        for k in np.argsort(xs, kind="stable"):
            p = c.points[k]
            if line_x and math.isinf(p.x) != math.isinf(c.points[prev].x):
                line_x.append(np.nan)
                line_y.append(np.nan)
            line_x.append(xs[k])
            line_y.append(p.vcr_kmh if p.mark() in (None, "below") else np.nan)
            prev = k
        line, = ax.plot(line_x, np.array(line_y, dtype=float), ls="--" if c.dashed else "-", marker=st["marker"],
                        ms=st["ms"], lw=st["lw"], zorder=st["zorder"], color=c.color,
                        label=c.label)
        if c.dashed:
            line.set_dashes(st["dashes"])
        color = line.get_color()
        for key in ("car_body", "flagged", "stable", "lost", "below"):
            if key in ("car_body", "flagged"):
                sel = [(x, p.vcr_kmh) for x, p in zip(xs, c.points)
                       if getattr(p, key) and p.vcr_kmh is not None]
            else:
                sel = [(x, p.drawn_kmh(notes.top)) for x, p in zip(xs, c.points)
                       if p.mark() == key]
            if not sel:
                continue
            used.add(key)
            sx, sy = zip(*sel)
            if key == "stable":  # the curve's own marker, hollow, nested like the curve
                marker, size = st["marker"], st["ms"] + 1.5
            else:
                marker = MARKS[key][0]
                size = {"car_body": 1.1, "flagged": 1.4}.get(key, 1.6) * st["ms"] + 2
            ax.plot(sx, sy, ls="none", marker=marker, ms=size, color=color,
                    mfc="none" if key in ("flagged", "stable") else color,
                    mew=2 if key == "car_body" else 1.4, zorder=st["zorder"] + 0.05)
        for p in c.points:
            if p.drawn_kmh(notes.top) is None:
                what = (f"{c.label}{''.join(f', {k}' for k in c.key)} at "
                        f"{notes.xname} = {p.x:g}")
                notes.not_drawn.append(f"{what}: {p.status}"
                                       + (f" ({p.reason})" if p.reason else ""))
    notes.marks |= used
    return used


def mark_top(ax, notes: Notes) -> None:
    """The dotted line at the top of the speed range that stable points sit on."""
    ax.axhline(notes.top, color="0.45", ls=":", lw=1.0, zorder=1)
    ax.annotate(f"stable to {notes.top:g} km/h", xy=(0.005, notes.top),
                xycoords=("axes fraction", "data"), xytext=(2, 2), textcoords="offset points",
                fontsize=7, color="0.3", va="bottom")


def key_handles(notes: Notes) -> list:
    """Legend entries (black proxies) for the marks used, and the points not drawn."""
    from matplotlib.lines import Line2D
    out = []
    for key in ("car_body", "flagged", "stable", "lost", "below"):
        if key in notes.marks:
            marker, text = MARKS[key]
            out.append(Line2D([], [], ls="none", marker=marker, color="k",
                              mfc="none" if key in ("flagged", "stable") else "k",
                              ms=10 if key == "below" else 7,
                              label=text.format(top=notes.top, low=notes.low)))
    for text in notes.lines():
        out.append(Line2D([], [], ls="none", label=text))
    return out

def figure_key(fig, notes: Notes) -> None:
    """The marks' key at the foot of the figure (constrained layout)."""
    handles = key_handles(notes)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=7,
                   frameon=False)


def value_colours(values):
    """Colours for the values of a second parameter: a colour map (logarithmic when the
    values span a decade or more), black for +inf and grey for -inf.

    Returns:
        (colour of a value, a ScalarMappable for the colour bar, the bar's ``extend``)
    """
    import matplotlib as mpl
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import ListedColormap, LogNorm, Normalize
    finite = sorted(float(v) for v in values if math.isfinite(v))
    log = spans_decade(finite)
    lo, hi = (finite[0], finite[-1]) if finite else (0.0, 1.0)
    if lo == hi:
        lo, hi = (lo / 2, hi * 2) if lo > 0 else (lo - 1.0, hi + 1.0)
    norm = LogNorm(lo, hi) if log else Normalize(lo, hi)
    base = mpl.colormaps["viridis"]
    cmap = ListedColormap(base(np.linspace(0.0, 0.88, 256))).with_extremes(over="black",
                                                                            under="0.6")

    def colour(v):
        if math.isinf(v):
            return cmap.get_over() if v > 0 else cmap.get_under()
        return cmap(norm(v))

    ends = (any(v == -math.inf for v in values), any(v == math.inf for v in values))
    extend = {(False, False): "neither", (False, True): "max", (True, False): "min",
              (True, True): "both"}[ends]
    return colour, ScalarMappable(norm=norm, cmap=cmap), extend


def finish_axes(ax, xscale: XScale, notes: Notes, used: set[str], drawn) -> None:
    """The dotted line of stable points (if any), the x axis and its slots, labels."""
    if "stable" in used:
        mark_top(ax, notes)
    xscale.apply(ax, label_with_unit(notes.xname), infinite_used(drawn), notes.xname)
    ax.set_ylabel("critical speed Vcr (km/h)")
    ax.grid(alpha=0.3)


def draw_panel(ax, curves: list[VcrCurve], xscale: XScale, notes: Notes) -> None:
    """One panel of curves against ``notes.xname``: coinciding curves named in their
    labels, every point drawn, the legend under the axes."""
    labels = coincidence_labels(
        [(c.label, {p.x: p.drawn_kmh(notes.top) for p in c.points}) for c in curves],
        describe_range(notes.xname))
    for c, label in zip(curves, labels):
        c.label = label
    used = draw_vcr(ax, curves, xscale, notes)
    finish_axes(ax, xscale, notes, used, curves)
    legend_below(ax)


def vcr_figure(series, xname: str, second=None, notes: Notes | None = None,
               title: str = ""):
    """A figure of Vcr against the parameter ``xname``.

    Args:
        series: ``(label, dashed, {second value or None: [VcrPoint, ...]})`` per model.
        second: ``(name, values)`` of a second parameter, or None. With it, each
            model's curves are coloured by the second value (a colour bar, logarithmic
            when the values span a decade or more) and the legend lists the models.
        notes: collects the marks used and the points not drawn.
    """
    notes = notes or Notes(xname=xname)
    fig, ax = subplots(figsize=(7.8, 5.8), layout="constrained")
    xscale = XScale([p.x for _, _, d in series for pts in d.values() for p in pts])
    if second is None:
        draw_panel(ax, [VcrCurve(label, d[None], dashed) for label, dashed, d in series],
                   xscale, notes)
    else:
        from matplotlib.lines import Line2D
        sname, svalues = second
        colour, mappable, extend = value_colours(svalues)
        labels = coincidence_labels(
            [(label, {(p.x, s): p.drawn_kmh(notes.top) for s, pts in d.items() for p in pts})
             for label, _, d in series])
        proxies, used, drawn = [], set(), []
        for i, ((_, dashed, d), label) in enumerate(zip(series, labels)):
            groups = coinciding_groups({s: {p.x: p.drawn_kmh(notes.top) for p in pts}
                                        for s, pts in d.items()})
            if len(groups) == 1 and len(groups[0]) == len(d):
                label += f" (the same at every {sname})"
            elif groups:
                label += "".join(f" ({sname} = {', '.join(short(v) for v in g)} coincide)"
                                 for g in groups)
            st = style(i)
            curves = [VcrCurve(label, pts, dashed, colour(s), (f"{sname} = {s:g}",))
                      for s, pts in d.items()]
            used |= draw_vcr(ax, curves, xscale, notes, [st] * len(curves))
            drawn += curves
            proxy = Line2D([], [], color="0.25", ls="--" if dashed else "-",
                           marker=st["marker"], ms=st["ms"], lw=st["lw"], label=label)
            if dashed:
                proxy.set_dashes(st["dashes"])
            proxies.append(proxy)
        legend_below(ax, proxies)
        bar = fig.colorbar(mappable, ax=ax, extend=extend, pad=0.02)
        ends = {"max": "; black: inf", "min": "; grey: -inf",
                "both": "; black: inf, grey: -inf"}.get(extend, "")
        bar.set_label(label_with_unit(sname) + ends)
        finish_axes(ax, xscale, notes, used, drawn)
    if title:
        ax.set_title(title, fontsize=8)
    figure_key(fig, notes)
    return fig
