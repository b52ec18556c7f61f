"""Parameters at run time: defaults from the manifest, overrides, validation.

Users name parameters by their canonical names (docs/parameters.md). The track is given by the
curve radius ``R`` (``inf`` on tangent track) and the superelevation ``phise``; the
kernels receive ``kappa = 1/R``. A curve to the other side negates both: a negative
``R`` with a positive ``phise`` puts the cant on the outside of the curve, which
:class:`Parameters` warns about (:class:`CantWarning`).

``R = inf`` is tangent track, as ``--track tangent`` is: ``kappa = 0`` and ``phise = 0``.
Wherever ``R = inf`` is set (``--set``, ``--params``, a ``--vary`` value), ``phise`` is
0 unless it is set too; a cant on straight track is then what was asked for, and
:class:`Parameters` says so (:class:`StraightCantWarning`).

Precedence, lowest first: built-in defaults, ``--track``, ``--friction``, ``--params FILE``,
``--set``.

``--friction dry|wet`` (``friction=`` in the API) sets Polach's creep law parameters
``kA``, ``kS``, ``mu_ratio``, ``mu_decay`` and the friction coefficient ``mu`` to the
values of Polach's table for dry or wet rail (:data:`FRICTION_PRESETS`, docs/creep.md);
the preset's name is recorded with the parameters (:meth:`Parameters.as_dict`).

The wheel-rail setup (:data:`SETUP`: ``gauge``, ``gauge_depth``, ``rail_incl``,
``flange_back``) is railhunt's own, not the kernels': the dimensions of the track and
the wheelset that the profile contact geometry (``python -m railhunt.contact``) is
computed from. The vehicle's contact laws named in :data:`SETUP_CONTACTS` use it; the
others (the paper's idealised contact) do not, and :func:`unused_by_vehicle` names the
setup parameters a run sets in vain.
"""

from __future__ import annotations

import math
import numbers
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from railhunt.model import kernels

KMH = 1.0 / 3.6  # m/s per km/h

TRACKS = {
    "tangent": {"R": math.inf, "phise": 0.0},
    "curved": None,  # the Appendix curve: the defaults of R and phise
}


#: Polach, "Creep forces in simulations of traction vehicles running on adhesion limit",
#: Wear 258 (2005) 992-1000, Table 2: the creep force law's parameters for the
#: comparisons with measurements on dry and on wet rail. mu is his mu0 (friction at
#: zero slip), mu_ratio his A, mu_decay his B (s/m).
FRICTION_PRESETS: dict[str, dict[str, float]] = {
    "dry": {"kA": 1.0, "kS": 0.4, "mu": 0.55, "mu_ratio": 0.4, "mu_decay": 0.6},
    "wet": {"kA": 0.3, "kS": 0.1, "mu": 0.3, "mu_ratio": 0.4, "mu_decay": 0.2},
}
FRICTION_SOURCE = "Polach, Wear 258 (2005) 992-1000, Table 2"

#: the steepest rail inclination (a tangent, either way) a rail may be laid at: 1:5
MAX_RAIL_INCL = 0.2

#: The wheel-rail setup, in SI units as every parameter: lengths in metres, the rail
#: inclination as a plain tangent (1:40 = 0.025). python -m railhunt.contact takes them
#: in mm by its own flags too (--gauge 1435 is gauge = 1.435).
SETUP_SOURCES = {
    "gauge": "EN 13848-1 (standard gauge 1435 mm)",
    "gauge_depth": "EN 13848-1 (gauge measured 14 mm below the running surface)",
    "rail_incl": "1:40, the usual inclination of standard-gauge track in Europe (1:20 also "
                 "in use)",
    "flange_back": "EN 13260 (nominal distance between the wheels' inner faces)",
}
_SETUP_ROWS = (
    ("gauge", "m", 1.435, True, "track gauge of the wheel-rail profiles, measured gauge_depth "
     "below the rail tops"),
    ("gauge_depth", "m", 0.014, True, "depth below the rail tops at which the gauge is measured"),
    ("rail_incl", "-", 0.025, False, "rail inclination towards the track centre, a tangent: "
     "1:40 = 0.025"),
    ("flange_back", "m", 1.360, True, "distance between the wheels' flange backs"),
)

#: The vehicle's contact laws (--contact) that take the wheel-rail setup. The paper's
#: tread and flange contact (constant conicity lam, half gauge a, clearance delta) do
#: not: a contact law on the profiles' geometry is named here, and the setup parameters
#: then work in the vehicle commands as any parameter does.
SETUP_CONTACTS: frozenset[str] = frozenset({"profile"})

#: parameters bounded above by 1 (Polach's reduction factors and friction ratio)
_AT_MOST_ONE = ("kA", "kS", "mu_ratio")
#: the parameters of Polach's creep law alone (the other laws do not depend on them)
POLACH = ("kA", "kS", "mu_ratio", "mu_decay")


class ParameterError(ValueError):
    """A parameter name or value that the model cannot take.

    Attributes:
        arg: the Python API argument the message is about (``"dof"``,
            ``"speed_range"``...), whose name starts the message; None for a parameter.
            The command line replaces that name by its flag (``--dof``).
    """

    def __init__(self, message: str, arg: str | None = None):
        super().__init__(message)
        self.arg = arg


def point_error(unit: str, n: int, values: dict, exc: ParameterError) -> ParameterError:
    """``exc`` about point (or design) ``n`` of a study, named by its varied ``values``:
    ``point 2 (kS = 0.9): ...``."""
    shown = ", ".join(f"{k} = {v:g}" for k, v in values.items())
    return ParameterError(f"{unit} {n} ({shown}): {exc}")


class UnusedParameterWarning(UserWarning):
    """A parameter set for a command that does not use it (the wheel-rail setup for the
    vehicle's idealised contact, a vehicle parameter for the contact geometry)."""


class CantWarning(UserWarning):
    """R and phise have opposite signs: the superelevation lifts the inner rail."""


class StraightCantWarning(CantWarning):
    """R = inf (straight track) with a superelevation set explicitly: a canted straight."""


@dataclass(frozen=True)
class ParamInfo:
    name: str
    unit: str
    default: float
    source: str
    assumed: bool
    positive: bool
    meaning: str


def _table() -> dict[str, ParamInfo]:
    man = kernels.manifest()
    entries = next(iter(man["modules"].values()))["params"]
    out = {}
    for e in entries:
        if e["name"] in ("kappa", "V"):
            continue
        out[e["name"]] = ParamInfo(e["name"], e["unit"], e["default"], e["source"],
                                   e["assumed"], e["positive"], e["meaning"])
    r = man["curve_radius"]
    out["R"] = ParamInfo("R", r["unit"], r["default"], r["source"], False, False, r["meaning"])
    for name, unit, default, positive, meaning in _SETUP_ROWS:
        out[name] = ParamInfo(name, unit, default, SETUP_SOURCES[name], False, positive, meaning)
    return out


_TABLE: dict[str, ParamInfo] | None = None

#: the names of the wheel-rail setup's parameters, in the table's order
SETUP = tuple(row[0] for row in _SETUP_ROWS)


def table() -> dict[str, ParamInfo]:
    """Every user-settable parameter, by name (the kernel's ``kappa`` is set as ``R``)."""
    global _TABLE
    if _TABLE is None:
        _TABLE = _table()
    return _TABLE


def to_float(name: str, value) -> float:
    """``value`` as a float, or a ParameterError naming ``name``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: expected a number, got {value!r}") from None


def number(name: str, value) -> float:
    """``value`` as a float if it is a real number (not a string, not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        hint = " (write numbers without quotes)" if isinstance(value, str) else ""
        raise ParameterError(f"{name}: expected a number, got {value!r}{hint}")
    return float(value)


def validate(name: str, value) -> float:
    """Check one parameter value (a number; text is converted by the caller, as
    :func:`parse_assignment` does); return it as a float.

    Raises:
        ParameterError: unknown name, not a number, NaN, infinite (except ``R``),
            negative or zero where the model needs a positive value.
    """
    info = table().get(name)
    if info is None:
        hint = " (set the curve radius R instead)" if name == "kappa" else ""
        hint = " (speeds are set by the speed range, not as a parameter)" if name == "V" else hint
        raise ParameterError(f"unknown parameter {name!r}{hint}; known: "
                             + ", ".join(sorted(table(), key=str.lower)))
    v = number(name, value)
    if math.isnan(v):
        raise ParameterError(f"{name}: NaN is not a value")
    if name == "R":
        if v == 0.0:
            raise ParameterError("R: a curve radius of 0 is not a track (use inf for tangent)")
        return v
    if math.isinf(v):
        raise ParameterError(f"{name}: must be finite, got {v}")
    if name == "phise":
        if abs(v) >= math.pi / 2:
            raise ParameterError(f"phise: superelevation {v:g} rad is outside -pi/2 to pi/2")
        return v
    if name == "rail_incl":
        if abs(v) > MAX_RAIL_INCL:
            raise ParameterError(f"rail_incl ({info.meaning}) must be between "
                                 f"-{MAX_RAIL_INCL:g} and {MAX_RAIL_INCL:g} (1:5 either way), "
                                 f"got {v:g}")
        return v
    if info.positive and v <= 0.0:
        raise ParameterError(f"{name} ({info.meaning}) must be positive, got {v:g}")
    if name in _AT_MOST_ONE and v > 1.0:
        raise ParameterError(f"{name} ({info.meaning}) must be at most 1, got {v:g}")
    if v < 0.0:
        raise ParameterError(f"{name} ({info.meaning}) must not be negative, got {v:g}")
    return v


def load_toml(path: Path) -> dict[str, float]:
    """Read a parameter file: ``name = value`` lines, at the top level and (or) under
    ``[parameters]``; values are TOML numbers (a quoted ``"1.2e6"`` is refused), and a
    name given in both places is refused."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError(f"parameter file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"parameter file {path} cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"parameter file {path} is not valid TOML: {exc}") from None
    table_ = data.pop("parameters", {})
    if not isinstance(table_, dict):
        raise ParameterError(f"parameter file {path}: 'parameters' is the name of the "
                             "optional table, not a parameter")
    both = sorted(set(data) & set(table_))
    if both:
        raise ParameterError(f"parameter file {path}: {', '.join(both)} given both at the "
                             "top level and in [parameters]; give each once")
    merged = {**data, **table_}
    for key, value in merged.items():
        if isinstance(value, dict):
            raise ParameterError(f"parameter file {path}: unexpected table [{key}]")
    try:
        return {k: validate(k, v) for k, v in merged.items()}
    except ParameterError as exc:
        raise ParameterError(f"parameter file {path}: {exc}") from None


def parse_assignment(text: str) -> tuple[str, float]:
    """``"Kpx=9e5"`` -> ``("Kpx", 900000.0)``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise ParameterError(f"--set {text!r}: expected NAME=VALUE")
    name = name.strip()
    if name in table():
        return name, validate(name, to_float(name, value.strip()))
    return name, validate(name, value)  # the unknown name, with the list of known ones


def friction_preset(name) -> dict[str, float]:
    """The parameters of Polach's ``name`` ("dry" or "wet") rail."""
    if not isinstance(name, str) or name not in FRICTION_PRESETS:
        raise ParameterError(f"unknown friction preset {name!r}; choose "
                             + " or ".join(FRICTION_PRESETS), arg="friction")
    return dict(FRICTION_PRESETS[name])


def check_polach(values: dict) -> None:
    """Polach's slip-area factor cannot exceed the adhesion-area one (``kS <= kA``)."""
    if values["kS"] > values["kA"]:
        raise ParameterError(
            f"kS ({values['kS']:g}) must not exceed kA ({values['kA']:g}): Polach's "
            "reduction in the slip area is at least that in the adhesion area")


def check_setup(values: dict) -> None:
    """The wheelset must fit the track: its flange backs closer than the gauge."""
    if values["flange_back"] >= values["gauge"]:
        raise ParameterError(
            f"flange_back ({values['flange_back']:g} m) must be less than gauge "
            f"({values['gauge']:g} m): the wheelset does not fit the track")


#: the parameters the checks of a whole set read (:func:`check_polach`, :func:`check_setup`,
#: and ``R = inf`` with ``phise``): whether any other parameter's value is valid does not
#: depend on the rest of the set
JOINT = frozenset({"kA", "kS", "flange_back", "gauge", "R", "phise"})


#: the parameters of the paper's conical contact that the profiles replace (the conicity,
#: and the dead-band flange's stiffness): the profile law does not depend on them
CONICAL_ONLY = ("lam", "Kr")


def unused_by_vehicle(names, contact: str) -> list[str]:
    """The parameters among ``names`` that the vehicle's contact law ``contact`` does not
    use: the wheel-rail setup unless the law is in :data:`SETUP_CONTACTS`, the conical
    contact's :data:`CONICAL_ONLY` where it is."""
    if contact in SETUP_CONTACTS:
        return [n for n in names if n in CONICAL_ONLY]
    return [n for n in names if n in SETUP]


def unused_text(names, contact: str) -> str:
    """Why the vehicle with ``contact`` does not use the parameters ``names``."""
    one = len(names) == 1
    if contact in SETUP_CONTACTS:
        return (f"{', '.join(names)} {'is a parameter' if one else 'are parameters'} of the "
                f"paper's conical contact; --contact {contact} takes the geometry from the "
                f"profiles and does not depend on {'it' if one else 'them'}")
    others = "|".join(c for c in kernels.CONTACTS if c not in SETUP_CONTACTS)
    return (f"{', '.join(names)} {'is a parameter' if one else 'are parameters'} of the "
            "wheel-rail profiles, used by python -m railhunt.contact and --contact profile; "
            f"the vehicle's --contact {others} does not depend on {'it' if one else 'them'}")


def cant_outside(R: float, phise: float) -> str | None:
    """The warning for a curve whose superelevation lifts the inner rail (R and phise of
    opposite signs), or None."""
    if math.isfinite(R) and R * phise < 0.0:
        return (f"R = {R:g} m and phise = {phise:g} rad have opposite signs: the cant is on "
                "the outside of the curve (for a curve to the other side negate both)")
    return None


def cant_on_straight(R: float, phise: float) -> str | None:
    """The warning for straight track (``R = inf``) with a superelevation, or None."""
    if math.isinf(R) and phise != 0.0:
        return (f"R = inf (straight track) with phise = {phise:g} rad: a cant on straight "
                "track, as set (R = inf alone is tangent track, phise = 0)")
    return None


def friction_text(friction: str | None) -> str:
    """What a heading or a plot's title says of the friction preset ``friction``:
    ``" (dry rail)"``, or "" for none."""
    return "" if friction is None else f" ({friction} rail)"


@dataclass(frozen=True)
class Parameters:
    """A full, validated parameter set. ``R = inf`` without ``phise`` among the
    overrides is tangent track (``phise = 0``), whatever the ``track``.

    ``friction`` names one of Polach's rails (:data:`FRICTION_PRESETS`), applied
    after the track and before the overrides; None: no preset.

    ``profile`` (a :class:`railhunt.wheelrail.vehicle.ProfileContact`: anything with a
    ``table(values)`` method giving an object with ``packed``, ``summary()`` and
    ``describe()``) is the geometry
    of ``--contact profile``: with it, :meth:`vector` carries the contact functions'
    table (computed from the profiles and these values: gauge, rail inclination,
    flange-back spacing, ``r0``) before the speed. None: no table (the other laws).

    Example:
        >>> Parameters({"Kpx": 1.2e6}, track="tangent").values["R"]
        inf
        >>> Parameters(friction="wet").values["kA"]
        0.3
    """

    overrides: dict = field(default_factory=dict)
    track: str = "curved"
    friction: str | None = None
    profile: object = None
    values: dict = field(init=False)

    def __post_init__(self):
        if self.track not in TRACKS:
            raise ParameterError(f"unknown track {self.track!r}; choose tangent or curved")
        if self.profile is not None and not callable(getattr(self.profile, "table", None)):
            raise ParameterError(
                f"profile must be a railhunt.wheelrail.vehicle.ProfileContact, got "
                f"{type(self.profile).__name__} {self.profile!r}", arg="profile")
        values = {name: info.default for name, info in table().items()}
        values.update(TRACKS[self.track] or {})
        if self.friction is not None:
            values.update(friction_preset(self.friction))
        for name, value in self.overrides.items():
            values[name] = validate(name, value)
        if math.isinf(values["R"]) and "phise" not in self.overrides:
            values["phise"] = 0.0  # R = inf is tangent track: no cant unless one is set
        check_polach(values)
        check_setup(values)
        object.__setattr__(self, "values", values)
        text = cant_outside(values["R"], values["phise"])
        if text:
            warnings.warn(CantWarning(text), stacklevel=3)
        text = cant_on_straight(values["R"], values["phise"])
        if text:
            warnings.warn(StraightCantWarning(text), stacklevel=3)

    def with_(self, **changes) -> "Parameters":
        """A copy with some parameters changed."""
        return Parameters({**self.overrides, **changes}, self.track, self.friction,
                          self.profile)

    def with_profile(self, profile) -> "Parameters":
        """A copy with the profile contact's geometry ``profile`` (None: without)."""
        return Parameters(dict(self.overrides), self.track, self.friction, profile)

    def contact_table(self):
        """The profile contact's table (:class:`railhunt.wheelrail.vehicle.VehicleTable`)
        of these values, or None without ``profile``; computed once.

        Raises:
            ParameterError: the profiles or the setup cannot give one (a file, a fit, no
                contact at some displacement), with the reason.
        """
        if self.profile is None:
            return None
        table = self.__dict__.get("_table")
        if table is None:
            try:  # the profiles' errors are ValueErrors (railhunt.wheelrail is above)
                table = self.profile.table(self.values)
            except ValueError as exc:
                raise ParameterError(f"profile contact: {exc}") from None
            object.__setattr__(self, "_table", table)
        return table

    @property
    def kappa(self) -> float:
        return 0.0 if math.isinf(self.values["R"]) else 1.0 / self.values["R"]

    def vector(self, V: float) -> np.ndarray:
        """The kernel parameter vector at speed ``V`` (m/s)."""
        base = self.__dict__.get("_base")
        if base is None:
            names = kernels.load(6, "linear").param_names
            vals = dict(self.values, kappa=self.kappa, V=0.0)
            base = np.array([vals[n] for n in names], dtype=float)
            object.__setattr__(self, "_base", base)
        table = self.contact_table()
        if table is not None:  # the table sits before the speed (railhunt.model.contactfn)
            base = self.__dict__.get("_with_table")
            if base is None:
                base = np.concatenate([self.__dict__["_base"][:-1], table.packed, [0.0]])
                object.__setattr__(self, "_with_table", base)
        p = base.copy()
        p[-1] = V  # the kernels take the speed last
        return p

    def contact_line(self) -> str:
        """The profile contact's geometry in one line (:meth:`contact_table`), or ""."""
        table = self.contact_table()
        return "" if table is None else table.summary()

    def assumed(self) -> list[str]:
        """Names of the parameters at a default that the paper does not give."""
        return [n for n, info in table().items()
                if info.assumed and self.values[n] == info.default]

    def friction_text(self) -> str:
        """What a result's heading says of the friction preset the values started from:
        ``" (dry rail)"``, or "" for none (the values as given)."""
        return friction_text(self.friction)

    def as_dict(self) -> dict[str, float | str | None]:
        """All values, JSON-safe (``R = inf`` as the string ``"inf"``), and the friction
        preset they started from (``"friction"``: "dry", "wet" or None)."""
        out: dict = {n: ("inf" if math.isinf(v) else v) for n, v in self.values.items()}
        out["friction"] = self.friction
        if self.profile is not None:
            out["profile"] = self.profile_record()
        return out

    def profile_record(self) -> dict | None:
        """What a result records of the profile contact (None without one): its spec,
        the same for every point of a study, and the SHA-256 of each profile's points
        (whatever the files are called): those the table was built from where it is
        built (a file may change later), else read now."""
        if self.profile is None:
            return None
        out = self.profile.describe()
        if not self.profile.conical:
            table = self.__dict__.get("_table")
            try:
                out["sha256"] = (table.digests() if table is not None
                                 else self.profile.digests())
            except ValueError:  # unreadable: the table reports it where it is built
                pass
        return out

    def given(self) -> dict[str, float]:
        """The values set on top of the defaults and the track: the friction preset's,
        then the overrides (what a study's points start from)."""
        return {**(friction_preset(self.friction) if self.friction else {}),
                **self.overrides}


def build(track: str = "curved", params_file: Path | None = None,
          sets: list[str] | tuple[str, ...] = (), friction: str | None = None,
          varied: dict | None = None) -> Parameters:
    """Parameters from the command line's ``--track``, ``--friction``, ``--params`` and
    ``--set``, then a study's ``varied`` values (its first point); one name given twice
    by ``--set`` is refused (not the last one silently kept)."""
    overrides = read_overrides(params_file, sets)
    overrides.update(varied or {})
    return Parameters(overrides, track, friction)


def read_overrides(params_file: Path | None = None,
                   sets: list[str] | tuple[str, ...] = ()) -> dict[str, float]:
    """The values of ``--params FILE`` and then ``--set``, each checked on its own (the
    set as a whole is checked by :class:`Parameters`)."""
    overrides: dict[str, float] = {}
    if params_file is not None:
        overrides.update(load_toml(params_file))
    given: dict[str, str] = {}
    for text in sets:
        name, value = parse_assignment(text)
        if name in given:
            raise ParameterError(f"--set {name} is given twice ({given[name]}, then "
                                 f"{text.strip()}): give it once")
        given[name] = text.strip()
        overrides[name] = value
    return overrides

