"""Rigid contact geometry of a wheelset on a track: for every lateral displacement on a
grid, the roll angle that makes both wheels touch their rails, and each wheel's contact
point, rolling radius and contact angle (yaw neglected, as in the field's
contact-geometry tables).

The method, vectorised over the whole grid of displacements ``y``:

1. Each side in its outward coordinate (:mod:`railhunt.wheelrail.track`): a wheel point
   at profile coordinate ``s`` with rolling radius ``r(s) = r_nominal - z_w(s)``, of a
   wheelset displaced by ``y`` and rolled by ``phi`` (left side up for ``phi > 0``), is
   at ``eta = p + (c + s) cos q + r sin q``, ``Z = zc + (c + s) sin q - r cos q``, with
   ``c`` the tape circle's distance from the wheelset centre, ``p = y``, ``q = phi`` on
   the left and ``p = -y``, ``q = -phi`` on the right.
2. For a given ``(y, phi)`` the wheel touches where the vertical gap to the rail,
   ``g(s) = Z - zc - z_rail(eta)``, is least (the profiles are C1 cubics through their
   points). Every local minimum of ``g`` on a 0.5 mm grid of wheel points is a
   candidate contact; the two lowest are refined by Newton's method on ``g'(s) = 0``.
   The grid is searched at every :data:`SEARCH_EVERY_MM` of displacement; at the
   displacements between, the candidates of the two searched neighbours are followed
   (Newton from their positions), and the lowest taken.
3. The roll makes the two least gaps equal (then ``zc`` lifts both wheels to touch):
   Newton's method on ``G_left(phi) - G_right(phi) = 0``, with the derivative from the
   envelope theorem (the gap's partial derivative at the fixed contact point), each
   candidate followed as the roll converges, from a start taken on a coarse grid of
   displacements. The searched displacements are searched again at the converged roll
   to confirm the candidates.
4. A contact-point jump (a contact moving by more than :data:`JUMP_MM` between
   neighbouring displacements) is where the two candidates' gaps are equal: found by
   linear interpolation of their difference between the two displacements (to about
   1e-6 mm), and reported with the contact positions and ``dr`` either side.

Tables are cached in the process by the SHA-256 of their inputs (profiles' points,
setup, grid).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

from railhunt.wheelrail.profiles import Profile, ProfileError
from railhunt.wheelrail.track import PlacedRail, Setup, place_rail

DEFAULT_HALF_RANGE_MM = 12.0
DEFAULT_STEP_MM = 0.01
#: spacing of the wheel points searched for the least gap, mm
SEARCH_STEP_MM = 0.5
#: displacements at which the wheel grid is searched (between them contacts are
#: followed), mm
SEARCH_EVERY_MM = 0.1
#: a contact moving more than this between neighbouring grid points is a jump, mm
JUMP_MM = 0.5
#: the roll iteration stops when the two least gaps agree to this, mm
GAP_TOLERANCE_MM = 1e-10
#: a contact more than this below a wheel's tape circle with the wheelset centred is on
#: the flange (EN 13715 measures the flange thickness 10 mm below): the flanges do not
#: fit between the rails, mm
CENTRED_FLANGE_MM = 10.0
#: a followed contact may move at most this far in one Newton step, mm
_MAX_STEP_MM = 0.25
#: ... and this far from where it started
_FOLLOW_MM = 3.0

_CACHE: dict[str, "ContactTable"] = {}
_CACHE_SIZE = 16


class _Side:
    """One wheel and its rail, in the side's outward coordinate."""

    def __init__(self, wheel: Profile, rail: PlacedRail, radius: float, centre: float,
                 label: str):
        self.wheel, self.rail, self.radius, self.centre, self.label = (
            wheel, rail, radius, centre, label)
        self.w = wheel.curve
        self.s_lo, self.s_hi = float(wheel.y[0]), float(wheel.y[-1])
        n = max(int(math.ceil((self.s_hi - self.s_lo) / SEARCH_STEP_MM)), 2)
        self.s_grid = np.linspace(self.s_lo, self.s_hi, n + 1)
        self.r_grid = radius - self.w(self.s_grid)
        self.eta_lo, self.eta_hi = float(rail.eta[0]), float(rail.eta[-1])

    def gap(self, s, p, q):
        """The gap g(s) = Z - zc - z_rail(eta) of the wheel point at profile coordinate
        ``s`` for poses (p, q), its first two derivatives in ``s``, the point's
        ``eta`` and rolling radius, and the gap's partial derivative in ``q``."""
        zw, dzw, ddzw = self.w.all(s)
        r = self.radius - zw
        u = self.centre + s
        cq, sq = np.cos(q), np.sin(q)
        eta = p + u * cq + r * sq
        de = cq - dzw * sq          # d eta / ds (r' = -z_w')
        zr, dzr, ddzr = self.rail.curve.all(eta)
        g = u * sq - r * cq - zr
        g1 = sq + dzw * cq - dzr * de
        g2 = ddzw * cq - ddzr * de * de + dzr * ddzw * sq
        gq = u * cq + r * sq - dzr * (r * cq - u * sq)
        return g, g1, g2, eta, r, gq

    def search(self, p, q):
        """Grid positions (mm) of the two lowest local minima of the gap per pose (NaN:
        none), and whether each is on the first or last wheel point above the rail (a
        profile's end, not a tangency)."""
        s, r = self.s_grid, self.r_grid
        u = self.centre + s
        cq, sq = np.cos(q)[:, None], np.sin(q)[:, None]
        eta = p[:, None] + u * cq + r * sq
        g = u * sq - r * cq - np.interp(eta, self.rail.eta, self.rail.z)
        g[(eta < self.eta_lo) | (eta > self.eta_hi)] = np.inf
        n, m = g.shape
        cand = np.full_like(g, np.inf)
        inner = (g[:, 1:-1] <= g[:, :-2]) & (g[:, 1:-1] < g[:, 2:])
        cand[:, 1:-1] = np.where(inner, g[:, 1:-1], np.inf)
        cand[:, 0] = np.where(g[:, 0] < g[:, 1], g[:, 0], np.inf)
        cand[:, -1] = np.where(g[:, -1] <= g[:, -2], g[:, -1], np.inf)
        two = np.argpartition(cand, 1, axis=1)[:, :2]
        vals = np.take_along_axis(cand, two, axis=1)
        swap = vals[:, 1] < vals[:, 0]
        two[swap] = two[swap][:, ::-1]
        vals[swap] = vals[swap][:, ::-1]
        valid = np.isfinite(g)
        any_valid = valid.any(axis=1)
        first = np.where(any_valid, valid.argmax(axis=1), -1)
        last = np.where(any_valid, m - 1 - valid[:, ::-1].argmax(axis=1), -1)
        edge = (two == first[:, None]) | (two == last[:, None])
        pos = np.where(np.isfinite(vals), s[two], np.nan)
        # a second minimum far above the first cannot take over: drop it
        pos[:, 1] = np.where(vals[:, 1] - vals[:, 0] < 0.05, pos[:, 1], np.nan)
        return pos, edge

    def follow(self, start, p, q):
        """The local minimum of the gap from each start position (mm; NaN: none) for
        poses (p, q): Newton's method on g'(s) = 0, each step at most
        :data:`_MAX_STEP_MM` and downhill where g is not convex (a measured profile's
        noise), kept within :data:`_FOLLOW_MM` of the start and inside the wheel.

        Returns s, g (inf where there is no start), eta, r, dg/dq and whether the
        point is a contact inside both profiles (not where one ends)."""
        none = np.isnan(start)
        s = np.where(none, 0.5 * (self.s_lo + self.s_hi), start)
        act = np.flatnonzero(~none)
        a = np.maximum(s - _FOLLOW_MM, self.s_lo)[act]
        b = np.minimum(s + _FOLLOW_MM, self.s_hi)[act]
        seen_a = np.zeros(act.size, dtype=bool)   # g' < 0 seen at a, g' > 0 at b
        seen_b = np.zeros(act.size, dtype=bool)
        for _ in range(60):
            if not act.size:
                break
            sa = s[act]
            _, g1, g2 = self.gap(sa, p[act], q[act])[:3]
            down, up = g1 < 0, g1 > 0
            a, seen_a = np.where(down, sa, a), seen_a | down
            b, seen_b = np.where(up, sa, b), seen_b | up
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = sa - g1 / g2
            good = (g2 > 0) & (newton >= a) & (newton <= b)
            walk = np.where(down, np.minimum(sa + _MAX_STEP_MM, b), np.maximum(sa - _MAX_STEP_MM, a))
            s_new = np.where(good, newton, np.where(seen_a & seen_b, 0.5 * (a + b), walk))
            s[act] = s_new
            going = (np.abs(s_new - sa) > 1e-9) & (b - a > 1e-9)
            act, a, b, seen_a, seen_b = act[going], a[going], b[going], seen_a[going], seen_b[going]
        g, g1, _, eta, r, gq = self.gap(s, p, q)
        tiny = 1e-6
        ok = ((eta > self.eta_lo + tiny) & (eta < self.eta_hi - tiny)
              & (s > self.s_lo + tiny) & (s < self.s_hi - tiny) & ~none)
        return s, np.where(none, np.inf, g), eta, r, gq, ok


@dataclass
class Jump:
    """A contact-point jump on one wheel at displacement ``y`` (mm): the contact
    position on the wheel and the rail (each profile's lateral coordinate, mm) and
    ``dr`` (mm) on the grid points either side of it."""

    side: str
    y: float
    wheel_before: float
    wheel_after: float
    rail_before: float
    rail_after: float
    dr_before: float
    dr_after: float

    def as_dict(self) -> dict:
        return {"side": self.side, "y_mm": self.y,
                "wheel_mm": [self.wheel_before, self.wheel_after],
                "rail_mm": [self.rail_before, self.rail_after],
                "dr_mm": [self.dr_before, self.dr_after]}


@dataclass
class ContactTable:
    """The contact geometry on a grid of lateral displacements.

    Lengths in mm, angles in rad; ``y > 0`` towards the left rail. Per displacement:
    ``roll`` (left side up > 0), ``z_axle`` (the axle centre's height above the top of
    the rails), per wheel ``r_*`` (rolling radius), ``delta_*`` (contact angle: the wheel
    profile's slope at the contact point against the axle, positive where the radius
    grows towards the flange), ``wheel_*`` and ``rail_*`` (contact positions in each
    profile's own lateral coordinate), ``eta_*`` (the contact's distance from the track
    centre); ``dr = r_left - r_right``.
    """

    setup: Setup
    y: np.ndarray
    roll: np.ndarray
    z_axle: np.ndarray
    r_left: np.ndarray
    r_right: np.ndarray
    delta_left: np.ndarray
    delta_right: np.ndarray
    wheel_left: np.ndarray
    wheel_right: np.ndarray
    rail_left: np.ndarray
    rail_right: np.ndarray
    eta_left: np.ndarray
    eta_right: np.ndarray
    jumps: list[Jump] = field(default_factory=list)
    key: str = ""
    roll_included: bool = True

    COLUMNS = ("y", "roll", "z_axle", "r_left", "r_right", "dr", "delta_left", "delta_right",
               "wheel_left", "wheel_right", "rail_left", "rail_right", "eta_left", "eta_right")
    UNITS = {"roll": "rad", "delta_left": "rad", "delta_right": "rad"}

    @property
    def dr(self) -> np.ndarray:
        return self.r_left - self.r_right

    def at(self, y: float) -> dict:
        """Every column linearly interpolated at displacement ``y`` (mm)."""
        return {c: float(np.interp(y, self.y, getattr(self, c))) for c in self.COLUMNS}

    def contact_distance(self, y: float = 0.0) -> float:
        """Lateral distance between the two contact points at displacement ``y``, mm."""
        return float(np.interp(y, self.y, self.eta_left + self.eta_right))

    def conicity(self, amplitudes_mm=None, strict: bool = False, step: float | None = None):
        """EN 15302 equivalent conicity of this table's ``dr`` (see
        :func:`railhunt.wheelrail.conicity.equivalent_conicity`), with the contact
        points' distance at the centred position as ``e`` and the wheels' mean nominal
        radius as ``r0``; ``step`` (mm, a multiple of the grid's) samples ``dr`` more
        coarsely first (EN 15302's reference results use 0.1 mm)."""
        from railhunt.wheelrail import conicity as con
        y, dr = self.y, self.dr
        if step is not None:
            k = max(1, int(round(step / (y[1] - y[0]))))
            centre = int(np.argmin(np.abs(y)))
            y, dr = y[centre % k::k], dr[centre % k::k]
        r0 = 0.5 * (self.setup.radius_left + self.setup.radius_right)
        amps = con.DEFAULT_AMPLITUDES_MM if amplitudes_mm is None else amplitudes_mm
        return con.equivalent_conicity(y, dr, self.contact_distance(0.0), r0, amps,
                                       label="the contact table's dr", strict=strict)

    def column_names(self) -> list[str]:
        return [f"{c}_{self.UNITS.get(c, 'mm')}" for c in self.COLUMNS]

    def rows(self) -> np.ndarray:
        return np.column_stack([getattr(self, c) for c in self.COLUMNS])


def _sides(setup: Setup) -> tuple[_Side, _Side]:
    c = setup.tape_circle
    left = _Side(setup.wheel_left, place_rail(setup.rail_left, setup.inclination_left,
                                              setup.gauge, setup.gauge_depth, "left"),
                 setup.radius_left, c, "left")
    right = _Side(setup.wheel_right, place_rail(setup.rail_right, setup.inclination_right,
                                                setup.gauge, setup.gauge_depth, "right"),
                  setup.radius_right, c, "right")
    return left, right


class _Contacts:
    """Each side's candidate contacts (a few per displacement), followed as the roll
    changes; the lowest is the contact."""

    def __init__(self, side: _Side, sign: float, y: np.ndarray, searched: np.ndarray):
        self.side, self.sign, self.y, self.searched = side, sign, y, searched
        self.start = None

    def seed(self, phi):
        """Search the searched displacements; every displacement gets the candidates of
        its two searched neighbours (the searched ones their own)."""
        rows = self.searched
        pos, _ = self.side.search(self.sign * self.y[rows], self.sign * phi[rows])
        k = np.searchsorted(rows, np.arange(self.y.size), side="right") - 1
        k = np.minimum(np.maximum(k, 0), rows.size - 1)
        k2 = np.minimum(k + 1, rows.size - 1)
        start = np.concatenate([pos[k], pos[k2]], axis=1)
        own = np.full(self.y.size, -1)
        own[rows] = np.arange(rows.size)
        mine = own >= 0
        start[mine] = np.concatenate([pos[own[mine]], np.full((mine.sum(), 2), np.nan)], axis=1)
        self.start = start

    def evaluate(self, phi):
        """The contact for roll ``phi``: every candidate followed, the lowest taken.
        Returns s, G, eta, r, dG/dq, ok (per displacement)."""
        n, k = self.start.shape
        p = np.repeat(self.sign * self.y, k)
        q = np.repeat(self.sign * phi, k)
        s, g, eta, r, gq, ok = self.side.follow(self.start.ravel(), p, q)
        s, g, eta, r, gq, ok = (a.reshape(n, k) for a in (s, g, eta, r, gq, ok))
        start = np.where(np.isfinite(g), s, np.nan)
        # candidates that have met another are followed once from now on
        for j in range(1, k):
            same = (np.abs(start[:, j:j + 1] - start[:, :j]) < 1e-6).any(axis=1)
            start[same, j] = np.nan
        self.start = start
        best = np.argmin(g, axis=1)[:, None]
        pick = [np.take_along_axis(a, best, axis=1)[:, 0] for a in (s, g, eta, r, gq, ok)]
        self.candidates = (s, g)
        return tuple(pick)


def _searched_rows(y: np.ndarray) -> np.ndarray:
    step = y[1] - y[0] if y.size > 1 else 1.0
    every = max(1, int(round(SEARCH_EVERY_MM / step)))
    rows = np.arange(0, y.size, every)
    return rows if rows[-1] == y.size - 1 else np.append(rows, y.size - 1)


def _solve(left: _Side, right: _Side, y: np.ndarray, phi0=None, roll: bool = True):
    """Roll and contacts for displacements ``y`` (mm): steps 2 and 3 of the module
    docstring, from the roll ``phi0`` (default 0). With ``roll`` false the wheelset is
    kept level. Returns phi, the two sides' contacts (s, G, eta, r, dG/dq, ok) and
    their candidates."""
    phi = np.zeros_like(y) if (phi0 is None or not roll) else phi0.copy()
    rows = _searched_rows(y)
    cl, cr = _Contacts(left, 1.0, y, rows), _Contacts(right, -1.0, y, rows)
    for _ in range(6):
        cl.seed(phi)
        cr.seed(phi)
        for _ in range(60):
            a, b = cl.evaluate(phi), cr.evaluate(phi)
            if not roll:
                break
            f = a[1] - b[1]
            if np.all(np.abs(f) < GAP_TOLERANCE_MM):
                break
            phi = phi - f / (a[4] + b[4])
        # confirm on the searched displacements at the converged roll
        sl, _ = left.search(y[rows], phi[rows])
        sr, _ = right.search(-y[rows], -phi[rows])
        fl = left.follow(sl[:, 0], y[rows], phi[rows])[1]
        fr = right.follow(sr[:, 0], -y[rows], -phi[rows])[1]
        if not ((fl < a[1][rows] - 1e-9).any() or (fr < b[1][rows] - 1e-9).any()):
            break
    return phi, a, b, (cl, cr)


def _no_contact(side: _Side, y: np.ndarray, bad: np.ndarray, eta: np.ndarray) -> ProfileError:
    i = int(np.flatnonzero(bad)[0])
    where = ("beyond the end of the rail profile" if not (side.eta_lo < eta[i] < side.eta_hi)
             else "at the end of the wheel profile")
    return ProfileError(
        f"no contact between the {side.label} wheel ({side.wheel.name}) and the {side.label} "
        f"rail ({side.rail.profile.name}) at y = {y[i]:+.4g} mm: the least gap is {where} "
        f"(wheel y from {side.s_lo:g} to {side.s_hi:g} mm); the profiles must cover the "
        "contact region at every displacement (or narrow the range)")


def _evaluate(left: _Side, right: _Side, y: np.ndarray, phi0=None, roll: bool = True):
    phi, a, b, cands = _solve(left, right, y, phi0, roll)
    for side, c in ((left, a), (right, b)):
        if not np.all(c[5]):
            raise _no_contact(side, y, ~c[5], c[2])
    return phi, a, b, cands


def _columns(left: _Side, right: _Side, y, phi, cl, cr) -> dict:
    out = {"y": y, "roll": phi, "z_axle": -0.5 * (cl[1] + cr[1])}
    for side, c, key in ((left, cl, "left"), (right, cr, "right")):
        s, eta, r = c[0], c[2], c[3]
        out[f"r_{key}"] = r
        out[f"delta_{key}"] = np.arctan(side.w(s, 1))
        out[f"wheel_{key}"] = s
        out[f"eta_{key}"] = eta
        out[f"rail_{key}"] = side.rail.to_profile(eta, side.rail.curve(eta))
    return out


def _locate_jumps(left: _Side, right: _Side, cols: dict, cands) -> list[Jump]:
    """Step 4 of the module docstring: where each jump's two candidates have equal
    gaps, between the displacements either side of it (at the roll there)."""
    y, phi = cols["y"], cols["roll"]
    jumps = []
    for side, key, sign, cand in ((left, "left", 1.0, cands[0]), (right, "right", -1.0,
                                                                 cands[1])):
        s = cols[f"wheel_{key}"]
        idx = np.flatnonzero(np.abs(np.diff(s)) > JUMP_MM)
        if not idx.size:
            continue
        # each candidate followed across the jump: the one before at the point after,
        # and the one after at the point before
        p0, p1 = sign * y[idx], sign * y[idx + 1]
        q0, q1 = sign * phi[idx], sign * phi[idx + 1]
        g_before_at0 = side.follow(s[idx], p0, q0)[1]
        g_after_at0 = side.follow(s[idx + 1], p0, q0)[1]
        g_before_at1 = side.follow(s[idx], p1, q1)[1]
        g_after_at1 = side.follow(s[idx + 1], p1, q1)[1]
        d0 = g_before_at0 - g_after_at0   # <= 0: the first candidate is the contact
        d1 = g_before_at1 - g_after_at1   # >= 0: the second is
        # a contact that only moves fast is followed from one point to the other: that
        # is not a jump (two distinct minima must exist on both sides of it)
        s_before_at1 = side.follow(s[idx], p1, q1)[0]
        s_after_at0 = side.follow(s[idx + 1], p0, q0)[0]
        real = ((np.abs(s_before_at1 - s[idx + 1]) > JUMP_MM)
                & (np.abs(s_after_at0 - s[idx]) > JUMP_MM))
        idx, d0, d1 = idx[real], d0[real], d1[real]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d1 != d0, -d0 / (d1 - d0), 0.5)
        t = np.where(np.isfinite(t), np.minimum(np.maximum(t, 0.0), 1.0), 0.5)
        y_jump = y[idx] + t * (y[idx + 1] - y[idx])
        dr = cols["r_left"] - cols["r_right"]
        for j, i in enumerate(idx):
            jumps.append(Jump(key, float(y_jump[j]), float(s[i]), float(s[i + 1]),
                              float(cols[f"rail_{key}"][i]), float(cols[f"rail_{key}"][i + 1]),
                              float(dr[i]), float(dr[i + 1])))
    return sorted(jumps, key=lambda jp: (jp.y, jp.side))


def grid(half_range: float = DEFAULT_HALF_RANGE_MM, step: float = DEFAULT_STEP_MM) -> np.ndarray:
    """Displacements -half_range .. half_range every ``step`` mm (0 included)."""
    if not (math.isfinite(half_range) and half_range > 0):
        raise ProfileError(f"the range of displacements must be a positive number of mm, got "
                           f"{half_range!r}")
    if not (math.isfinite(step) and 0 < step <= half_range):
        raise ProfileError(f"the displacement step must be positive and at most the range, "
                           f"got {step!r}")
    n = int(round(half_range / step))
    return np.arange(-n, n + 1) * step


def table_key(setup: Setup, y: np.ndarray, roll: bool = True) -> str:
    """SHA-256 of everything a table depends on: the setup, the grid, the roll."""
    h = hashlib.sha256(setup.digest().encode())
    h.update(np.ascontiguousarray(y, dtype=float).tobytes())
    h.update(b"roll" if roll else b"level")
    return h.hexdigest()


def contact_table(setup: Setup, half_range: float = DEFAULT_HALF_RANGE_MM,
                  step: float = DEFAULT_STEP_MM, roll: bool = True) -> ContactTable:
    """The contact geometry of ``setup`` for displacements ``-half_range .. half_range``
    every ``step`` mm (cached in the process by the hash of the inputs).

    Args:
        setup: profiles and track.
        half_range, step: the grid of lateral displacements, mm.
        roll: find the roll that makes both wheels touch (rigid contact); false keeps
            the wheelset level and finds each wheel's contact on its own (the way the
            EN 15302 reference results are computed).

    Raises:
        ProfileError: a profile does not cover the contact at some displacement, or the
            wheelset does not fit the track (a flange touches with it centred).
    """
    y = grid(half_range, step)
    key = table_key(setup, y, roll)
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    # where a wheel misses its rail the search meets NaN gaps: that is reported as a
    # ProfileError below, not as numpy's warning
    with np.errstate(invalid="ignore", divide="ignore"):
        table = _table(setup, y, step, roll, key)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = table
    return table


def _table(setup: Setup, y: np.ndarray, step: float, roll: bool, key: str) -> ContactTable:
    left, right = _sides(setup)
    phi0 = None
    if roll:
        # the roll on a coarse grid first, as the start for the fine grid
        coarse = y[:: max(1, int(round(0.25 / step)))]
        if coarse[-1] != y[-1]:
            coarse = np.append(coarse, y[-1])
        phi0 = np.interp(y, coarse, _evaluate(left, right, coarse)[0])
    phi, cl, cr, cands = _evaluate(left, right, y, phi0, roll)
    cols = _columns(left, right, y, phi, cl, cr)
    centre = int(np.argmin(np.abs(y)))
    for k, wheel, radius in (("left", setup.wheel_left, setup.radius_left),
                             ("right", setup.wheel_right, setup.radius_right)):
        below = cols[f"r_{k}"][centre] - radius
        if below > CENTRED_FLANGE_MM:
            raise ProfileError(
                f"with the wheelset centred the {k} wheel ({wheel.name}) touches its rail "
                f"{below:.3g} mm below its tape circle, on its flange: flange-back spacing "
                f"{setup.flange_back:g} mm and gauge {setup.gauge:g} mm leave the flanges no "
                "room between the rails")
    return ContactTable(setup, **cols, jumps=_locate_jumps(left, right, cols, cands),
                        key=key, roll_included=roll)
