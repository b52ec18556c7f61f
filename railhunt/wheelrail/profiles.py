"""Wheel and rail profiles: the built-in S1002 and 60E1, generated from their standards'
definitions, and profiles read from two-column text files.

Coordinates (millimetres), the same for every profile:

- wheel: lateral coordinate ``y`` from the tape circle (the nominal running circle,
  where the wheel has its nominal radius), positive outward, towards the field side;
  the flange is at negative ``y`` and the back of the flange at ``y = -70`` (the tape
  circle is 70 mm from the flange back, as in EN 13715). Height ``z`` upward, zero at
  the tape circle: the rolling radius at ``y`` is ``r_nominal - z(y)``, so the flange
  tip is the lowest point (``z = -28`` for S1002).
- rail: lateral coordinate ``y`` positive outward (the gauge face at negative ``y``),
  height ``z`` upward, in the rail's own upright frame (the built-in 60E1 has its origin
  at the top of the head, on the rail's axis). The track setup
  (:mod:`railhunt.wheelrail.track`) tilts it by the rail inclination and places it by
  the gauge; a file already in track coordinates is used with inclination 0.

A profile must be a function ``z(y)``: strictly monotonic lateral coordinates, which
the built-in ones are over the part that can touch.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

#: the tape circle's distance from the flange back (EN 13715), mm
TAPE_CIRCLE_FROM_FLANGE_BACK = 70.0
#: fewest points a profile file may have
MIN_POINTS = 20
#: largest lateral spacing between neighbouring points of a profile file, mm
MAX_GAP_MM = 1.0
#: arc-length spacing of the built-in profiles' points, mm
BUILTIN_STEP_MM = 0.02


class ProfileError(ValueError):
    """A profile, a profile file or a track setup that cannot be used (the message
    names the file, line or value)."""


@dataclass(frozen=True, eq=False)
class Profile:
    """One wheel or rail profile as points of a function ``z(y)`` (mm).

    Attributes:
        name: ``S1002``, ``60E1``, ``cone:LAM``, ``circle:R`` or the file's path.
        kind: ``wheel`` or ``rail``.
        y: lateral coordinates, strictly increasing, mm (conventions in the module
            docstring).
        z: heights, mm.
        source: where the points come from (the standard's definition or the file).
    """

    name: str
    kind: str
    y: np.ndarray
    z: np.ndarray
    source: str
    _curve: list = field(default_factory=list, repr=False)

    @property
    def curve(self) -> "Curve":
        """The C1 cubic through the points (``curve(y, 1)`` is the slope)."""
        if not self._curve:
            self._curve.append(Curve(self.y, self.z))
        return self._curve[0]

    def digest(self) -> str:
        """SHA-256 of the kind and the points: equal digests, equal profiles."""
        h = hashlib.sha256(self.kind.encode())
        h.update(np.ascontiguousarray(self.y, dtype=float).tobytes())
        h.update(np.ascontiguousarray(self.z, dtype=float).tobytes())
        return h.hexdigest()

    def describe(self) -> dict:
        return {"name": self.name, "kind": self.kind, "source": self.source,
                "points": int(self.y.size), "y_range_mm": [float(self.y[0]), float(self.y[-1])],
                "sha256": self.digest()}


class Curve:
    """A C1 piecewise cubic (Hermite) through points ``(x, f)``, with each point's slope
    from the parabola through it and its neighbours: exact for quadratics, local (a
    noisy point disturbs only its two intervals) and numpy-only, so building and
    evaluating it costs microseconds per point. Outside ``[x[0], x[-1]]`` the end
    intervals' cubics are continued.
    """

    def __init__(self, x: np.ndarray, f: np.ndarray):
        x = np.asarray(x, dtype=float)
        f = np.asarray(f, dtype=float)
        h = np.diff(x)
        d = np.diff(f) / h
        m = np.empty_like(f)
        # three-point slopes on an uneven grid (second order), one-sided at the ends
        m[1:-1] = (h[1:] * d[:-1] + h[:-1] * d[1:]) / (h[:-1] + h[1:])
        m[0] = d[0] + (d[0] - m[1]) if x.size > 2 else d[0]
        m[-1] = d[-1] + (d[-1] - m[-2]) if x.size > 2 else d[-1]
        self.x, self.f, self.h = x, f, h
        # per interval: f = f0 + t*(c1 + t*(c2 + t*c3)) in t = x - x0
        self.c1 = m[:-1]
        self.c2 = (3 * d - 2 * m[:-1] - m[1:]) / h
        self.c3 = (m[:-1] + m[1:] - 2 * d) / h**2

    def _interval(self, x: np.ndarray) -> np.ndarray:
        i = np.searchsorted(self.x, x, side="right") - 1
        return np.minimum(np.maximum(i, 0), self.h.size - 1)

    def __call__(self, x, nu: int = 0) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        i = self._interval(x)
        t = x - self.x[i]
        c1, c2, c3 = self.c1[i], self.c2[i], self.c3[i]
        if nu == 0:
            return self.f[i] + t * (c1 + t * (c2 + t * c3))
        if nu == 1:
            return c1 + t * (2 * c2 + 3 * t * c3)
        return 2 * c2 + 6 * t * c3

    def all(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, slope and second derivative at ``x`` (one interval search)."""
        x = np.asarray(x, dtype=float)
        i = self._interval(x)
        t = x - self.x[i]
        c1, c2, c3 = self.c1[i], self.c2[i], self.c3[i]
        return (self.f[i] + t * (c1 + t * (c2 + t * c3)), c1 + t * (2 * c2 + 3 * t * c3),
                2 * c2 + 6 * t * c3)


def _by_arc_length(y: np.ndarray, z: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points at equal arc-length spacing ``step`` along the dense polyline (y, z), the
    end points kept: steep parts (a flange, a rail's gauge face) get as many points per
    millimetre of surface as flat ones."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(y), np.diff(z)))])
    n = max(int(math.ceil(s[-1] / step)), 2)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.interp(t, s, y), np.interp(t, s, z)


# --- S1002 (EN 13715) ---------------------------------------------------------------
# The standard defines the profile by eight sections, each a polynomial or a circle in
# the lateral coordinate y (mm, from the tape circle, positive outward) giving the
# radius increase F(y) above the tape circle: z = -F. Coefficients and section
# bounds as the standard tabulates them.
S1002_BOUNDS = (-70.0, -62.764705882, -49.662510381, -39.764473993, -38.426669071,
                -35.0, -26.0, 32.15796, 60.0)  # H | G | F | E | D | C | B | A
_S1002_A = (1.364323640, 0.066666667)
_S1002_B = (0.0, 3.358537058e-02, 1.565681624e-03, 2.810427944e-05, 5.844240864e-08,
            1.562379023e-08, 5.309217349e-15, 5.957839843e-12, 2.646656573e-13)
_S1002_C = (4.320221063e+03, 1.038384026e+03, 1.065501873e+02, 6.051367875,
            2.054332446e-01, 4.169739389e-03, 4.687195829e-05, 2.252755540e-07)
_S1002_D = (16.446, 13.0, 26.210665)             # F = AD - sqrt(BD^2 - (y + CD)^2)
_S1002_E = (93.576667419, 2.747477419)           # F = -AE - BE y
_S1002_F = (8.834924130, 20.0, 58.558326413)     # F = AF + sqrt(BF^2 - (y + CF)^2)
_S1002_G = (16.0, 12.0, 55.0)
_S1002_H = (9.519259302, 20.5, 49.5)


def _circle(y, a, b, c, sign):
    return a + sign * np.sqrt(np.maximum(b * b - (y + c) ** 2, 0.0))


def s1002_radius_increase(y) -> np.ndarray:
    """S1002's radius above the tape circle, ``F(y)`` (mm), section by section as EN
    13715 defines it; ``y`` in [-70, 60] mm (the flange back to the end of section A)."""
    y = np.asarray(y, dtype=float)
    b = _S1002_B
    c = _S1002_C
    poly_b = (b[0] - b[1] * y + b[2] * y**2 - b[3] * y**3 + b[4] * y**4 - b[5] * y**5
              + b[6] * y**6 - b[7] * y**7 + b[8] * y**8)
    poly_c = -(c[0] + c[1] * y + c[2] * y**2 + c[3] * y**3 + c[4] * y**4 + c[5] * y**5
               + c[6] * y**6 + c[7] * y**7)
    values = [_circle(y, *_S1002_H, +1), _circle(y, *_S1002_G, +1), _circle(y, *_S1002_F, +1),
              -_S1002_E[0] - _S1002_E[1] * y, _circle(y, *_S1002_D, -1), poly_c, poly_b,
              _S1002_A[0] - _S1002_A[1] * y]
    edges = S1002_BOUNDS
    conds = [(edges[i] <= y) & (y < edges[i + 1]) for i in range(8)]
    conds[-1] = conds[-1] | (y == edges[-1])
    return np.select(conds, values, default=np.nan)


def s1002() -> Profile:
    """The S1002 wheel (EN 13715) from the flange back (y = -70 mm) to the end of
    section A (y = 60 mm)."""
    y = np.linspace(S1002_BOUNDS[0], S1002_BOUNDS[-1], 26_001)
    y, _ = _by_arc_length(y, -s1002_radius_increase(y), BUILTIN_STEP_MM)
    y = np.unique(y)
    # the points on the definition itself (the arc length only spaces them)
    return Profile("S1002", "wheel", y, -s1002_radius_increase(y),
                   "EN 13715 S1002, sections A to H")


# --- 60E1 (EN 13674-1) ----------------------------------------------------------------
# The head: a crown arc R300 to x = 20.456/2 mm, R80 to x = 52.053/2 mm, R13 down to
# the flank, which falls at 1:20 (1 mm outward per 20 mm down) to the fillet R3 with
# the underside of the head (a 1:2.75 slope that meets the rail axis 51 mm below the
# top). Each arc is tangent to the next; x from the rail axis, z from the top.
E60E1_ARCS = ((300.0, 20.456 / 2), (80.0, 52.053 / 2), (13.0, None))
E60E1_FLANK = 1.0 / 20.0        # outward per downward
E60E1_UNDERSIDE = (2.75, 51.0)  # run per rise of the underside, its depth on the axis
E60E1_FILLET = 3.0


def e60e1_geometry() -> dict:
    """The 60E1 head's construction points (mm, half head, x >= 0): arc centres, the
    junctions and the lower end of the flank (where the R3 fillet begins)."""
    (ra, xa), (rb, xb), (rc, _) = E60E1_ARCS
    ca = np.array([0.0, -ra])
    pa = np.array([xa, ca[1] + math.sqrt(ra * ra - xa * xa)])
    cb = ca + (ra - rb) * (pa - ca) / ra            # internally tangent at pa
    pb = np.array([xb, cb[1] + math.sqrt(rb * rb - (xb - cb[0]) ** 2)])
    cc = cb + (rb - rc) * (pb - cb) / rb            # internally tangent at pb
    down = np.array([E60E1_FLANK, -1.0]) / math.hypot(E60E1_FLANK, 1.0)
    normal = np.array([-down[1], down[0]])          # outward normal of the flank
    pc = cc + rc * normal                           # R13 meets the flank here
    run, depth = E60E1_UNDERSIDE
    under = np.array([run, 1.0]) / math.hypot(run, 1.0)   # from the axis outward, up
    q = np.array([0.0, -depth])
    # intersection pc + t*down = q + u*under
    t, _u = np.linalg.solve(np.column_stack([down, -under]), q - pc)
    corner = pc + t * down
    half_angle = 0.5 * math.acos(float(np.dot(-down, -under)))
    flank_end = corner - (E60E1_FILLET / math.tan(half_angle)) * down
    return {"crown_centre": ca, "crown_end": pa, "r80_centre": cb, "r80_end": pb,
            "r13_centre": cc, "r13_end": pc, "flank_end": flank_end}


def _arc_points(centre, radius, p0, p1, step):
    a0 = math.atan2(p0[1] - centre[1], p0[0] - centre[0])
    a1 = math.atan2(p1[1] - centre[1], p1[0] - centre[0])
    n = max(int(math.ceil(abs(a1 - a0) * radius / step)), 1)
    a = np.linspace(a0, a1, n + 1)
    return centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)


def e60e1() -> Profile:
    """The 60E1 rail head (EN 13674-1), upright, origin at the top on the rail's axis,
    both sides down to the lower end of each flank."""
    g = e60e1_geometry()
    top = np.array([0.0, 0.0])
    parts = [_arc_points(g["crown_centre"], E60E1_ARCS[0][0], top, g["crown_end"], BUILTIN_STEP_MM),
             _arc_points(g["r80_centre"], E60E1_ARCS[1][0], g["crown_end"], g["r80_end"],
                         BUILTIN_STEP_MM),
             _arc_points(g["r13_centre"], E60E1_ARCS[2][0], g["r80_end"], g["r13_end"],
                         BUILTIN_STEP_MM)]
    n = max(int(math.ceil(np.linalg.norm(g["flank_end"] - g["r13_end"]) / BUILTIN_STEP_MM)), 1)
    t = np.linspace(0.0, 1.0, n + 1)
    parts.append((g["r13_end"][0] + t * (g["flank_end"][0] - g["r13_end"][0]),
                  g["r13_end"][1] + t * (g["flank_end"][1] - g["r13_end"][1])))
    x = np.concatenate([p[0][1:] if i else p[0] for i, p in enumerate(parts)])
    z = np.concatenate([p[1][1:] if i else p[1] for i, p in enumerate(parts)])
    y = np.concatenate([-x[:0:-1], x])
    z = np.concatenate([z[:0:-1], z])
    return Profile("60E1", "rail", y, z,
                   "EN 13674-1 60E1 head: R300, R80, R13, flank 1:20")


# --- idealised profiles (tests, the paper's conical wheels) ---------------------------

def conical_wheel(lam: float, y_min: float = -70.0, y_max: float = 65.0) -> Profile:
    """A conical wheel without a flange: ``z = lam * y`` (rolling radius
    ``r_nominal - lam*y``), the paper's wheel."""
    if not (math.isfinite(lam) and 0.0 < lam < 1.0):
        raise ProfileError(f"cone:{lam:g}: the conicity must be between 0 and 1")
    y = np.linspace(y_min, y_max, int(round((y_max - y_min) / 0.1)) + 1)
    return Profile(f"cone:{lam:g}", "wheel", y, lam * y, f"cone of conicity {lam:g}")


def circular_rail(radius: float, half_width: float | None = None) -> Profile:
    """A rail head that is a circular arc of ``radius`` mm (top at the origin), over
    +-``half_width`` mm (default: where the arc is 60 degrees steep)."""
    if not (math.isfinite(radius) and radius > 0.0):
        raise ProfileError(f"circle:{radius:g}: the radius must be a positive number of mm")
    w = radius * math.sin(math.radians(60.0)) if half_width is None else half_width
    a = np.linspace(-math.asin(w / radius), math.asin(w / radius), 4001)
    return Profile(f"circle:{radius:g}", "rail", radius * np.sin(a),
                   radius * (np.cos(a) - 1.0), f"circular head of radius {radius:g} mm")


BUILTIN_WHEELS = {"S1002": s1002}
BUILTIN_RAILS = {"60E1": e60e1, "UIC60": e60e1}


# --- files ------------------------------------------------------------------------------

def read_text(path: Path, label: str, error: type[Exception] = ProfileError) -> str:
    """The text of ``path``, or ``error`` naming ``label`` and why it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise error(f"{label} cannot be read: {reason}") from None


def parse_points(text: str, label: str, columns: str = "lateral coordinate and height, mm"
                 ) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Two columns of numbers (mm) from ``text``: separated by spaces, tabs, a comma or a
    semicolon; ``#`` starts a comment; blank lines are skipped.

    Returns:
        The two columns and each point's line number.

    Raises:
        ProfileError: naming ``label`` and the line that is not two finite numbers.
    """
    a, b, lines = [], [], []
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].replace(",", " ").replace(";", " ").strip()
        if not line:
            continue
        parts = line.split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ProfileError(f"{label}, line {no}: {raw.strip()[:60]!r} is not two numbers "
                               f"({columns})") from None
        if len(values) != 2:
            raise ProfileError(f"{label}, line {no}: {len(values)} values, expected two "
                               f"({columns})")
        if not all(math.isfinite(v) for v in values):
            raise ProfileError(f"{label}, line {no}: {raw.strip()[:60]!r} is not finite")
        a.append(values[0])
        b.append(values[1])
        lines.append(no)
    return np.array(a), np.array(b), lines


def check_points(y: np.ndarray, z: np.ndarray, lines: list[int], label: str,
                 min_points: int = MIN_POINTS, max_gap: float | None = MAX_GAP_MM):
    """Points in increasing lateral order (a file in decreasing order is reversed).

    Raises:
        ProfileError: too few points, a lateral coordinate that does not go on in the
            same direction (naming the two lines), or a gap wider than ``max_gap``.
    """
    if y.size == 0:
        raise ProfileError(f"{label}: no points (the file is empty or only comments)")
    if y.size < min_points:
        raise ProfileError(f"{label}: {y.size} points; a profile needs at least {min_points}")
    step = np.diff(y)
    direction = 1.0 if step[0] > 0 else -1.0
    bad = np.flatnonzero(step * direction <= 0)
    if bad.size:
        i = int(bad[0])
        raise ProfileError(f"{label}, lines {lines[i]} and {lines[i + 1]}: the lateral coordinate "
                           f"goes from {y[i]:g} to {y[i + 1]:g} mm; it must be strictly "
                           f"{'increasing' if direction > 0 else 'decreasing'} (a profile is a "
                           "function of the lateral coordinate)")
    if direction < 0:
        y, z, lines = y[::-1].copy(), z[::-1].copy(), lines[::-1]
    gaps = np.diff(y)
    if max_gap is not None and gaps.max() > max_gap:
        i = int(np.argmax(gaps))
        raise ProfileError(f"{label}, lines {lines[i]} and {lines[i + 1]}: a gap of "
                           f"{gaps[i]:.3g} mm between y = {y[i]:g} and {y[i + 1]:g} mm; "
                           f"points must be at most {max_gap:g} mm apart")
    return y, z, lines


def read_profile(path: Path | str, kind: str) -> Profile:
    """A profile from a two-column text file (lateral coordinate, height; mm), in the
    coordinates of the module docstring.

    Raises:
        ProfileError: the file cannot be read, is empty, holds a line that is not two
            numbers, is not monotonic in its lateral coordinate, has fewer than
            :data:`MIN_POINTS` points or a gap wider than :data:`MAX_GAP_MM`; a wheel
            that does not reach its tape circle (y = 0) or has its flange at positive y.
    """
    path = Path(path)
    label = f"{kind} profile {path}"
    text = read_text(path, label)
    y, z, lines = parse_points(text, label)
    y, z, lines = check_points(y, z, lines, label)
    if kind == "wheel":
        if not (y[0] <= 0.0 <= y[-1]):
            raise ProfileError(f"{label}: lateral coordinates {y[0]:g} to {y[-1]:g} mm do not "
                               "reach the tape circle (y = 0), where the nominal radius is")
        lowest = int(np.argmin(z))
        if y[lowest] > 0.0:
            raise ProfileError(f"{label}: its lowest point (the flange, z = {z[lowest]:g} mm) is "
                               f"at y = {y[lowest]:g} mm; the lateral coordinate must increase "
                               "outward, the flange at negative y")
    return Profile(str(path), kind, y, z, f"file {path}")


@lru_cache(maxsize=None)
def _built(make) -> Profile:
    """A built-in profile, made once per process (S1002 takes 8 ms to build, and every
    point of a profile-contact study asks for its wheels): its points read-only."""
    prof = make()
    prof.y.setflags(write=False)
    prof.z.setflags(write=False)
    return prof


def profile(spec: str, kind: str) -> Profile:
    """A built-in profile by name (``S1002``; ``60E1``, ``UIC60``; ``cone:LAM``;
    ``circle:R``) or else a file path.

    Raises:
        ProfileError: as :func:`read_profile`, or a malformed ``cone:``/``circle:``.
    """
    builtin = BUILTIN_WHEELS if kind == "wheel" else BUILTIN_RAILS
    key = spec.strip()
    prefix = "cone:" if kind == "wheel" else "circle:"
    names = ", ".join(list(builtin) + [prefix + ("LAM" if kind == "wheel" else "R")])
    if not key:
        raise ProfileError(f"{kind} profile: the name is empty; give a built-in profile "
                           f"({names}) or a file")
    for name, make in builtin.items():
        if key.upper() == name.upper():
            return _built(make)
    if key.lower().startswith(prefix):
        try:
            value = float(key[len(prefix):])
        except ValueError:
            raise ProfileError(f"{kind} {spec!r}: expected {prefix}NUMBER") from None
        return conical_wheel(value) if kind == "wheel" else circular_rail(value)
    path = Path(key)
    if not path.exists():
        raise ProfileError(f"{kind} {spec!r} is neither a built-in profile ({names}) nor a "
                           "file")
    return read_profile(path, kind)


def write_profile(path: Path | str, prof: Profile) -> None:
    """Write ``prof`` as the two-column text :func:`read_profile` reads."""
    head = (f"# {prof.kind} profile {prof.name}: {prof.source}\n"
            "# lateral coordinate (mm, positive outward), height (mm, upward)\n")
    body = "".join(f"{a:.6f} {b:.6f}\n" for a, b in zip(prof.y, prof.z))
    Path(path).write_text(head + body, encoding="utf-8")
