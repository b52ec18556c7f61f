"""The Python API's arguments, checked at the boundary.

:func:`railhunt.linear.search.critical_speed` and :func:`railhunt.linear.search.scan` (and the
commands, through them) take the model's choices, the parameters and the speeds as
plain Python values. Each is checked here, before anything is loaded or computed, and
refused with a :class:`~railhunt.params.ParameterError` in the API's own terms
(``dof must be one of 6, 14, 20, 21, got '20'``) whose ``arg`` names the argument, so
that the command line can name its flag instead (``--dof``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

from railhunt.model import kernels
from railhunt.model.params import TRACKS, ParameterError, Parameters

#: km/h: the default speed range of a search
SPEED_RANGE = (10.0, 700.0)
#: km/h: the lowest speed analysed. The creepages are velocities divided by V, so the
#: creep forces, and the Jacobian's largest eigenvalues, grow as 1/V while the rightmost
#: real part tends to zero as V: the sign of the margin drowns in round-off as V -> 0
#: (at 1e-7 km/h a spurious positive real part of 5e-8 1/s beside eigenvalues of
#: -1.2e11 1/s). At 1 km/h the spread is 1e4 1/s against a margin of -0.02 1/s,
#: far above round-off, and no railway question needs a lower speed.
MIN_SPEED_KMH = 1.0
#: km/h: the highest speed analysed. The speed record on rails is 574.8 km/h (TGV, 2007)
#: and the paper's figures end at 700 km/h; 1500 km/h, about 2.6 times the record, leaves
#: room to study where the model's own instabilities lie (the 6-DOF curve's second Hopf
#: point is near 950 km/h) while every speed analysed stays one a railway vehicle could
#: be designed for. Far beyond it the creep forces fall as 1/V and the tread-contact
#: equilibrium is a curiosity of the equations (at 55,000 km/h creep beta reaches 10^6),
#: and the march's record of equilibria (one per step of at most 30 km/h) would run out.
MAX_SPEED_KMH = 1500.0
#: why speeds are bounded, for messages
LOW_SPEED_TEXT = (f"speeds must be >= {MIN_SPEED_KMH:g} km/h (the creep forces grow as 1/V: "
                  "the model is singular as V -> 0)")
HIGH_SPEED_TEXT = (f"speeds must be <= {MAX_SPEED_KMH:g} km/h (2.6 times the speed record on "
                   "rails, 574.8 km/h)")


def speed_bound(speed_kmh: float) -> str:
    """The bound ``speed_kmh`` breaks, said (for a speed outside the bounds)."""
    return LOW_SPEED_TEXT if not speed_kmh >= MIN_SPEED_KMH else HIGH_SPEED_TEXT


def _one_of(arg: str, value, allowed) -> None:
    raise ParameterError(f"{arg} must be one of {', '.join(map(repr, allowed))}, "
                         f"got {value!r}", arg=arg)


def dof(value) -> int:
    """6, 14, 20 or 21; an integral float (``20.0``) is taken as its integer."""
    n = None
    if not isinstance(value, bool) and isinstance(value, numbers.Real):
        if isinstance(value, numbers.Integral) or float(value).is_integer():
            n = int(value)
    if n not in kernels.DOFS:
        raise ParameterError(f"dof must be one of {', '.join(map(str, kernels.DOFS))}, "
                             f"got {value!r}", arg="dof")
    return n


def choice(arg: str, value, allowed) -> str:
    """``value`` if it is one of the strings ``allowed``."""
    if not isinstance(value, str) or value not in allowed:
        _one_of(arg, value, allowed)
    return value


def model(dof_, creep, equations) -> tuple[int, str, str]:
    """The model's three choices, checked."""
    return (dof(dof_), choice("creep", creep, kernels.CREEPS),
            choice("equations", equations, kernels.EQUATIONS))


def contact(value) -> str:
    """The contact model: "tread" (the paper's), "flange" or "profile"."""
    return choice("contact", value, kernels.CONTACTS)


def _speed(arg: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{arg} must be speeds in km/h (numbers), got {value!r}", arg=arg)
    return float(value)


def speed_range(value) -> tuple[float, float]:
    """``(low, high)`` in km/h, ``MIN_SPEED_KMH <= low < high <= MAX_SPEED_KMH``; None is
    the default :data:`SPEED_RANGE`."""
    if value is None:
        return SPEED_RANGE
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ParameterError(f"speed_range must be two speeds (low, high) in km/h, "
                             f"got {value!r}", arg="speed_range")
    lo, hi = (_speed("speed_range", v) for v in value)
    if math.isnan(lo) or math.isnan(hi) or hi <= lo:
        raise ParameterError(f"speed_range {lo:g}:{hi:g} km/h must be increasing",
                             arg="speed_range")
    if lo < MIN_SPEED_KMH:
        raise ParameterError(f"speed_range {lo:g}:{hi:g} km/h: {LOW_SPEED_TEXT}",
                             arg="speed_range")
    if hi > MAX_SPEED_KMH:
        raise ParameterError(f"speed_range {lo:g}:{hi:g} km/h: {HIGH_SPEED_TEXT}",
                             arg="speed_range")
    return lo, hi


def speeds(values) -> np.ndarray:
    """Speeds in km/h, each from ``MIN_SPEED_KMH`` to ``MAX_SPEED_KMH``."""
    if isinstance(values, (str, bytes, Mapping)) or not hasattr(values, "__iter__"):
        raise ParameterError(f"speeds must be a sequence of speeds in km/h, got {values!r}",
                             arg="speeds")
    out = np.array([_speed("speeds", v) for v in values], dtype=float)
    bad = out[~((out >= MIN_SPEED_KMH) & (out <= MAX_SPEED_KMH))]
    if bad.size:
        raise ParameterError(f"speeds: got {bad[0]:g} km/h; {speed_bound(bad[0])}",
                             arg="speeds")
    return out


def parameters(params, track: str | None) -> Parameters:
    """A :class:`Parameters` from ``params`` (None, a dict of overrides by name, or a
    Parameters) and ``track`` ("curved", "tangent" or None).

    A Parameters carries its own track: ``track`` must then be None or the same (a
    different one is refused rather than silently ignored or half applied, since the
    Parameters' overrides may set R and phise themselves).
    """
    if track is not None:
        choice("track", track, tuple(TRACKS))
    if isinstance(params, Parameters):
        if track is not None and track != params.track:
            raise ParameterError(
                f"track {track!r} conflicts with params, a Parameters made for the "
                f"{params.track!r} track: give the track to Parameters(..., track={track!r}) "
                "or pass the overrides as a dict", arg="track")
        return params
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        raise ParameterError(
            "params must be a Parameters, a dict of overrides by name such as "
            f"{{'Kpx': 1.2e6}}, or None; got {type(params).__name__} {params!r}",
            arg="params")
    return Parameters(dict(params), track or "curved")
