"""The points of a study: one critical-speed search per point of a grid or sample, and
the row of ``results.csv`` it gives (a failed equilibrium is a row too, with why)."""

from __future__ import annotations

from dataclasses import dataclass

from railhunt.linear.analysis import EquilibriumError
from railhunt.linear.search import critical_speed
from railhunt.model.params import JOINT, SETUP, ParameterError, Parameters, point_error


@dataclass(frozen=True)
class Point:
    dof: int
    creep: str
    values: tuple[float, ...]

    def key(self) -> tuple[str, ...]:
        return (str(self.dof), self.creep) + tuple(repr(v) for v in self.values)


#: the result columns of a row (docs/critical-speed.md, "What the results mean"): ``kind`` holds
#: the kind of each interval (hunting, divergence) in the order of ``intervals``;
#: ``first_flagged_kmh`` each flag with the lowest speed it appears at, as
#: ``flange@549.17+saturated@639.17``
RESULT_COLUMNS = ["vcr_kmh", "frequency_hz", "mode", "mode_body", "intervals", "kind", "flags",
                  "first_flagged_kmh", "equilibrium_lost_kmh", "hopf_kmh", "omega", "l1",
                  "criticality", "status", "message"]


def _fmt(v) -> str:
    return "" if v is None else repr(v)


def names_of(axes) -> tuple[str, ...]:
    return tuple(a.name for a in axes)


#: the parameters the profile contact's table depends on (the setup and the radius)
GEOMETRY_PARAMS = frozenset(SETUP) | {"r0"}


def check_combinations(params: Parameters, names: tuple[str, ...], combos,
                       unit: str = "point") -> None:
    """Refuse a study whose points include a parameter set the model cannot take as a
    whole (Polach's ``kS > kA``), before anything is written.

    A point is checked whole only if it holds something no point before it did: a value
    of a parameter not in :data:`~railhunt.model.params.JOINT` or
    :data:`GEOMETRY_PARAMS`, or a combination of the values of those in them (the only
    ones the checks of a whole set and the profile contact's table read). A grid of a
    million points is checked in a second, and the first bad point is the one named.

    Raises:
        ParameterError: naming the first such point.
    """
    base = params.given()
    # the profile contact's geometry depends on the setup and r0 alone: each distinct
    # setup of the points is computed once here, so a bad one is refused now
    geometric = [i for i, n in enumerate(names) if n in GEOMETRY_PARAMS]
    joint = [i for i, n in enumerate(names) if n in JOINT or n in GEOMETRY_PARAMS]
    single = [(i, set()) for i in range(len(names)) if i not in joint]
    seen: set[tuple] = set()
    checked: set[tuple] = set()
    for n, values in enumerate(combos):
        key = tuple(values[i] for i in joint)
        if key in checked and all(values[i] in done for i, done in single):
            continue
        try:
            point = Parameters(dict(base, **dict(zip(names, values))), params.track,
                               profile=params.profile)
            setup = tuple(values[i] for i in geometric)
            if params.profile is not None and setup not in seen:
                seen.add(setup)
                point.contact_table()
        except ParameterError as exc:
            raise point_error(unit, n, dict(zip(names, values)), exc) from None
        checked.add(key)
        for i, done in single:
            done.add(values[i])


def compute_point(point: Point, names: tuple[str, ...], base: dict, track: str,
                  speed_range: tuple[float, float], equations: str = "paper",
                  contact: str = "tread", profile=None) -> dict:
    """One grid point: a row of results.csv (never raises for a failed equilibrium or a
    kernel overflow: the row says ``failed`` and why); ``profile``: the profile
    contact's geometry (:class:`railhunt.wheelrail.vehicle.ProfileContact`)."""
    params = Parameters(dict(base, **dict(zip(names, point.values))), track, profile=profile)
    try:
        result = critical_speed(point.dof, point.creep, params, speed_range=speed_range,
                                equations=equations, contact=contact)
    except EquilibriumError as exc:
        result = exc
    return result_row(point, names, result, contact)


def compute_line(points: list[Point], names: tuple[str, ...], base: dict, track: str,
                 speed_range: tuple[float, float], equations: str = "paper",
                 contact: str = "tread", profile=None) -> list[dict]:
    """The rows of points along the first varied parameter (one model, the second
    varied value fixed), by continuation of the Hopf curves (:mod:`railhunt.linear.hopfcurve`)
    from a full search at the first."""
    from railhunt.linear import hopfcurve
    params = [Parameters(dict(base, **dict(zip(names, p.values))), track, profile=profile)
              for p in points]
    results = hopfcurve.line(points[0].dof, points[0].creep, equations, params, names[0],
                             speed_range, contact)
    return [result_row(p, names, r, contact) for p, (r, _) in zip(points, results)]


def result_row(point: Point, names: tuple[str, ...], result, contact: str = "tread") -> dict:
    """The row of results.csv of ``point``: its result, or the EquilibriumError that
    ended its search (``failed``, with why), computed with the ``contact`` model."""
    row = {"dof": str(point.dof), "creep": point.creep, "contact": contact}
    row.update({n: repr(v) for n, v in zip(names, point.values)})
    if isinstance(result, EquilibriumError):
        row.update(dict.fromkeys(RESULT_COLUMNS, ""), status="failed", message=str(result))
        return row
    r = result.as_dict()
    if r["status"] == "outside-model":
        message = result.outside_model_text()
    elif r["vcr_kmh"] is None:
        message = f"no instability up to {result.top_kmh:.2f} km/h"
    else:
        message = ""
    row.update({
        "vcr_kmh": _fmt(r["vcr_kmh"]), "frequency_hz": _fmt(r["frequency_hz"]),
        "mode": " ".join(r["mode"]), "mode_body": r["mode_body"] or "",
        "intervals": ";".join(f"{a}-{'' if b is None else b}" for a, b in r["intervals"]),
        "kind": ";".join(iv["kind"] for iv in r["interval_details"]),
        "flags": "+".join(r["flags"]),
        "first_flagged_kmh": "+".join(f"{k}@{v!r}" for k, v in r["first_flagged_kmh"].items()),
        "equilibrium_lost_kmh": _fmt(r["equilibrium_lost_kmh"]),
        "hopf_kmh": _fmt(r["hopf_kmh"]), "omega": _fmt(r["omega"]), "l1": _fmt(r["l1"]),
        "criticality": r["criticality"] or "",
        "status": r["status"], "message": message,
    })
    return row
