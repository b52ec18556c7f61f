"""The vehicle on the profiles: the contact geometry as the kernels take it.

``--contact profile`` runs the vehicle model with the contact functions of docs/model.md
("Profile contact") in place of the paper's conical geometry (35): for each wheelset,
as functions of its lateral displacement ``y``, the rolling radii ``r_L``, ``r_R``, the
contact angles ``delta_L``, ``delta_R`` and the roll ``phi_w``. They come from the rigid
contact geometry of the profiles (:mod:`railhunt.wheelrail.geometry`, yaw neglected),
and reach the kernels as a table inside the parameter vector
(:mod:`railhunt.model.contactfn`).

Contact-point jumps make the functions discontinuous (a radius or an angle jumps where
a second point of contact takes over); the kernels need their derivatives to the third
order (the Hopf forms), so each function is smoothed first: convolved with a Gaussian of
standard deviation :data:`DEFAULT_SMOOTHING_MM` (``--smoothing``), then interpolated by
a quintic spline with breakpoints every :func:`breakpoint_spacing` mm. The smoothing
length is reported with every result (docs/contact.md measures how Vcr depends on it).

The table covers ``+-range_mm`` (:data:`DEFAULT_RANGE_MM`, through flange contact);
beyond it each function continues along its tangent, and a wheelset out there is
outside the table (the commands flag it).

Kept from the paper (stated with every result): constant Kalker coefficients and equal
vertical loads on both wheels; the half gauge ``a`` of the creep moments stays the
parameter ``a``.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from railhunt.model.params import ParameterError
from railhunt.wheelrail import geometry, profiles, track

#: standard deviation of the Gaussian the contact functions are smoothed with, mm
DEFAULT_SMOOTHING_MM = 0.5
#: the shortest smoothing length taken, mm (five breakpoints of the finest grid)
MIN_SMOOTHING_MM = 0.05
#: the table's half range of lateral displacements, mm
DEFAULT_RANGE_MM = 12.0
#: the finest breakpoint spacing of the splines, mm
MAX_BREAKPOINT_MM = 0.1
_CACHE: dict[str, "VehicleTable"] = {}
_CACHE_SIZE = 16


class ProfileContactError(profiles.ProfileError, ParameterError):
    """A profile contact that cannot be set up (a smoothing, a range): a ParameterError
    of the API as well."""


def breakpoint_spacing(smoothing_mm: float) -> float:
    """The splines' breakpoint spacing: :data:`MAX_BREAKPOINT_MM`, or a third of the
    smoothing length where that is shorter, on the geometry grid (0.01 mm)."""
    h = min(MAX_BREAKPOINT_MM, smoothing_mm / 3.0)
    return max(geometry.DEFAULT_STEP_MM, round(h / geometry.DEFAULT_STEP_MM)
               * geometry.DEFAULT_STEP_MM)


#: the four profiles of a setup, as ProfileContact and track.Setup name them
SIDES = ("wheel_left", "wheel_right", "rail_left", "rail_right")


@dataclass(frozen=True)
class ProfileContact:
    """Which geometry the vehicle's ``--contact profile`` runs on.

    Attributes:
        wheel_left, wheel_right, rail_left, rail_right: profiles by built-in name or
            file (:func:`railhunt.wheelrail.profiles.profile`).
        smoothing_mm: the Gaussian smoothing length of the contact functions, mm (at
            least :data:`MIN_SMOOTHING_MM`: a spline through an unsmoothed contact-point
            jump rings, and the equilibrium solver cannot follow it).
        range_mm: the table's half range, mm.
        conical: the paper's geometry (35) as a table instead of the profiles
            (``r_k - r0 = +-lam y``, ``delta_k = lam``, ``phi_w = lam y / a`` with the
            parameters' ``lam`` and ``a``): the profile law's check against ``tread``.

    The rail inclination, gauge, gauge depth, flange-back spacing (the setup
    parameters) and the wheels' radius (``r0``) are those of the parameters.
    """

    wheel_left: str = "S1002"
    wheel_right: str = "S1002"
    rail_left: str = "60E1"
    rail_right: str = "60E1"
    smoothing_mm: float = DEFAULT_SMOOTHING_MM
    range_mm: float = DEFAULT_RANGE_MM
    conical: bool = False

    def __post_init__(self):
        for name in ("smoothing_mm", "range_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProfileContactError(f"{name}: a number of mm, got {v!r}")
        if not MIN_SMOOTHING_MM <= self.smoothing_mm <= 5:
            raise ProfileContactError(
                f"smoothing {self.smoothing_mm:g} mm: must be between {MIN_SMOOTHING_MM:g} and "
                "5 mm (the contact-point jumps make the unsmoothed functions discontinuous, "
                "and the spline through a jump rings)")
        if not 2.0 <= self.range_mm <= 30.0:
            raise ProfileContactError(f"table range {self.range_mm:g} mm: must be between 2 "
                                      "and 30 mm")

    def setup(self, values: dict) -> track.Setup:
        """The wheelset and track of these profiles with the parameters ``values`` (SI)."""
        radius = float(f"{1000.0 * values['r0']:.12g}")
        mm = {k: float(f"{1000.0 * values[k]:.12g}") for k in ("gauge", "gauge_depth",
                                                            "flange_back")}
        return track.Setup(
            profiles.profile(self.wheel_left, "wheel"), profiles.profile(self.wheel_right, "wheel"),
            profiles.profile(self.rail_left, "rail"), profiles.profile(self.rail_right, "rail"),
            gauge=mm["gauge"], gauge_depth=mm["gauge_depth"], flange_back=mm["flange_back"],
            inclination_left=values["rail_incl"], inclination_right=values["rail_incl"],
            radius_left=radius, radius_right=radius)

    def table(self, values: dict) -> "VehicleTable":
        """The table of this geometry with the parameters ``values`` (:func:`vehicle_table`)."""
        return vehicle_table(self, values)

    def digests(self) -> dict[str, str]:
        """The SHA-256 of each of the four profiles' points (``profiles.Profile.digest``):
        what identifies a profile file's content, which its name does not.

        Raises:
            ProfileError: a profile that cannot be read.
        """
        return {side: profiles.profile(getattr(self, side), side.split("_")[0]).digest()
                for side in SIDES}

    def describe(self) -> dict:
        """JSON-safe: what every result with this contact records."""
        if self.conical:
            return {"geometry": "conical (35) as a table", "smoothing_mm": self.smoothing_mm,
                    "range_mm": self.range_mm}
        return {"geometry": "profiles", "wheel_left": self.wheel_left,
                "wheel_right": self.wheel_right, "rail_left": self.rail_left,
                "rail_right": self.rail_right, "smoothing_mm": self.smoothing_mm,
                "range_mm": self.range_mm,
                "breakpoint_mm": breakpoint_spacing(self.smoothing_mm),
                "kept_from_the_paper": "constant Kalker coefficients, equal vertical loads "
                                       "on both wheels, the half gauge a of the creep moments"}


@dataclass(frozen=True)
class VehicleTable:
    """A profile contact's table for the kernels.

    Attributes:
        contact: the spec.
        packed: the table's part of the parameter vector (railhunt.model.contactfn).
        y_mm: the breakpoints, mm; ``functions``: the smoothed functions there (SI: m,
            rad), shape (5, len(y_mm)), in contactfn.FUNCTIONS order.
        geometry: the unsmoothed contact table (None for the conical table).
        key: SHA-256 of everything the table depends on.
    """

    contact: ProfileContact
    packed: np.ndarray
    y_mm: np.ndarray
    functions: np.ndarray
    geometry: geometry.ContactTable | None
    key: str

    def summary(self) -> str:
        """One line: the geometry, its smoothing and the equivalent conicity at 3 mm."""
        c = self.contact
        if self.geometry is None:
            return (f"on the conical geometry (35) as a table, smoothing {c.smoothing_mm:g} mm")
        s = self.geometry.setup
        wheels = c.wheel_left if c.wheel_left == c.wheel_right else f"{c.wheel_left}|{c.wheel_right}"
        rails = c.rail_left if c.rail_left == c.rail_right else f"{c.rail_left}|{c.rail_right}"
        conicity = _conicity_3mm(self.geometry)
        incl = track.inclination_text(s.inclination_left)
        return (f"on {wheels}/{rails} at {incl}, gauge {s.gauge:g} mm, flange back "
                f"{s.flange_back:g} mm, smoothing {c.smoothing_mm:g} mm"
                + ("" if conicity is None else f" (tan gamma_e at 3 mm {conicity:.4f})")
                + (f"; {len(self.geometry.jumps)} contact-point jumps within "
                   f"+-{c.range_mm:g} mm" if self.geometry.jumps else ""))

    def digests(self) -> dict[str, str] | None:
        """The SHA-256 of the points of each of the four profiles this table was built
        from (None for the conical table)."""
        if self.geometry is None:
            return None
        s = self.geometry.setup
        return {side: getattr(s, side).digest()
                for side in SIDES}

    def describe(self) -> dict:
        out = dict(self.contact.describe())
        if self.geometry is not None:
            out["jumps"] = [j.as_dict() for j in self.geometry.jumps]
            out["tan_gamma_e_3mm"] = _conicity_3mm(self.geometry)
        return out


def _conicity_3mm(table: geometry.ContactTable) -> float | None:
    try:
        return float(table.conicity(np.array([3.0])).at(3.0))
    except profiles.ProfileError:
        return None


def _fit(y_mm: np.ndarray, columns: np.ndarray, smoothing_mm: float, step_mm: float,
         h_mm: float, range_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth ``columns`` (shape (5, len(y_mm)), on a grid of ``step_mm``) and fit each
    with a quintic spline on breakpoints every ``h_mm``: (packed, breakpoints, values)."""
    from scipy.interpolate import make_interp_spline
    from scipy.ndimage import gaussian_filter1d

    data = np.asarray(columns, dtype=float)
    if smoothing_mm > 0:
        data = gaussian_filter1d(data, smoothing_mm / step_mm, axis=1, mode="nearest")
    n = int(round(range_mm / h_mm))
    yb = np.arange(-n, n + 1) * h_mm
    values = np.array([np.interp(yb, y_mm, col) for col in data])
    xb = yb / 1000.0
    # third and fourth derivatives 0 at both ends: the knots are the breakpoints, evenly
    zero = np.zeros(len(data))
    bc = ([(3, zero), (4, zero)], [(3, zero), (4, zero)])
    spline = make_interp_spline(xb, values.T, k=5, bc_type=bc)
    h = xb[1] - xb[0]
    # the Taylor coefficients on each interval: derivatives 0..4 at its left end, the
    # fifth (constant on it) at its middle
    left, middle = xb[:-1], xb[:-1] + h / 2
    taylor = [spline(left, nu) for nu in range(5)] + [spline(middle, 5)]
    ascending = np.array([taylor[j] * h**j / math.factorial(j) for j in range(6)])
    from railhunt.model.contactfn import pack
    return pack(xb[0], h, np.transpose(ascending, (2, 1, 0))), yb, values  # (5, m, 6)


def vehicle_table(contact: ProfileContact, values: dict) -> VehicleTable:
    """The table of ``contact`` with the parameters ``values`` (SI), cached by the hash
    of its inputs.

    Raises:
        ProfileContactError or ProfileError: a profile that cannot be read, a setup that
            does not fit, no contact at some displacement.
    """
    h_mm = breakpoint_spacing(contact.smoothing_mm)
    spec = json.dumps({"contact": contact.describe(), "h": h_mm}, sort_keys=True)
    r0 = float(values["r0"])
    if contact.conical:
        key_src = spec + json.dumps([values["lam"], values["a"], r0])
        key = hashlib.sha256(key_src.encode()).hexdigest()
        hit = _CACHE.get(key)
        if hit is not None:
            return hit
        lam, a = float(values["lam"]), float(values["a"])
        y = geometry.grid(contact.range_mm, geometry.DEFAULT_STEP_MM)
        ym = y / 1000.0
        cols = np.array([lam * ym, -lam * ym, np.full_like(ym, lam), np.full_like(ym, lam),
                         lam * ym / a])
        packed, yb, fv = _fit(y, cols, 0.0, geometry.DEFAULT_STEP_MM, h_mm, contact.range_mm)
        table = VehicleTable(contact, packed, yb, fv, None, key)
    else:
        setup = contact.setup(values)
        geo = geometry.contact_table(setup, contact.range_mm, geometry.DEFAULT_STEP_MM)
        key = hashlib.sha256((spec + geo.key + repr(r0)).encode()).hexdigest()
        hit = _CACHE.get(key)
        if hit is not None:
            return hit
        cols = np.array([geo.r_left / 1000.0 - r0, geo.r_right / 1000.0 - r0,
                         geo.delta_left, geo.delta_right, geo.roll])
        packed, yb, fv = _fit(geo.y, cols, contact.smoothing_mm, geometry.DEFAULT_STEP_MM,
                              h_mm, contact.range_mm)
        table = VehicleTable(contact, packed, yb, fv, geo, key)
    if len(_CACHE) >= _CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = table
    return table


def for_contact(params, contact: str):
    """``params`` (a :class:`railhunt.model.params.Parameters`) with the default geometry,
    S1002 on 60E1 (:class:`ProfileContact`), where ``contact`` is "profile" and they have
    none: the kernels of that law read their table from ``p``."""
    if contact == "profile" and params.profile is None:
        return params.with_profile(ProfileContact())
    return params


def lateral_edge(params, contact: str) -> tuple[float, str]:
    """The lateral displacement where a wheelset leaves the model's contact (m) and its
    name: with profile contact the table's range (the flange is in the profiles), else
    the paper's flange clearance ``delta``."""
    if contact == "profile":
        mm = params.profile.range_mm if params.profile is not None else DEFAULT_RANGE_MM
        return mm / 1e3, "contact table's range"
    return float(params.values["delta"]), "flange clearance"
