"""Sensitivities of the critical speed to every parameter (``python -m railhunt.sensitivity``
prints them).

At the critical speed's Hopf point, ``dVcr/dp`` for every physical parameter comes
from the implicit function theorem on the Hopf system (one linear solve; see
:mod:`railhunt.linear.hopf`), not from repeated searches. The table is ranked by the
elasticity ``(p / Vcr) dVcr/dp``: the percentage change of Vcr for a one per cent
change of ``p``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from railhunt.linear.hopf import HopfPoint, speed_sensitivities
from railhunt.model.params import KMH, POLACH, Parameters, table


class NoHopfPointError(ValueError):
    """The case has no Hopf point at its critical speed to differentiate."""


@dataclass(frozen=True)
class Sensitivity:
    name: str
    value: float
    unit: str
    dvcr_dp: float       # km/h per unit of p
    elasticity: float    # (p / Vcr) dVcr/dp
    assumed: bool

    def as_dict(self) -> dict:
        return {"name": self.name, "value": "inf" if math.isinf(self.value) else self.value,
                "unit": self.unit, "dvcr_dp_kmh_per_unit": self.dvcr_dp,
                "elasticity": self.elasticity, "assumed": self.assumed}


def sensitivities(point: HopfPoint, params: Parameters) -> list[Sensitivity]:
    """``dVcr/dp`` and the elasticity of every parameter of the kernels at ``point``, ranked by
    |elasticity| (largest first). ``R`` enters the kernels as ``kappa = 1/R``."""
    names = point.forms.k.param_names
    dv = speed_sensitivities(point) / KMH  # km/h per unit of each kernel parameter
    by_kernel = dict(zip(names, dv))
    vcr = point.speed_kmh
    out = []
    for name, info in table().items():
        if name != "R" and name not in by_kernel:
            continue  # the wheel-rail setup: not an input of the kernels
        if name in POLACH and point.forms.k.creep != "polach":
            continue  # an input of the kernels that this creep law does not use
        if name == "lam" and point.forms.k.contact == "profile":
            continue  # the profiles' contact functions replace the conicity
        value = params.values[name]
        if name == "R":
            d = 0.0 if math.isinf(value) else -by_kernel["kappa"] / value ** 2
            elasticity = 0.0 if math.isinf(value) else d * value / vcr
        else:
            d = float(by_kernel[name])
            elasticity = d * value / vcr
        out.append(Sensitivity(name, value, info.unit, float(d), float(elasticity),
                               info.assumed and value == info.default))
    out.sort(key=lambda s: (-abs(s.elasticity), s.name))
    return out


def at_critical_speed(result) -> HopfPoint:
    """The Hopf point of a :class:`~railhunt.linear.search.CriticalResult`'s critical speed.

    Raises:
        NoHopfPointError: no crossing in the range, unstable from its lower end, a
            real eigenvalue, or a Hopf system that could not be solved (with why).
    """
    lo, hi = result.speed_range
    if result.vcr_kmh is None:
        raise NoHopfPointError(f"no crossing in the speed range {lo:g}:{hi:g} km/h (stable"
                               + (f" up to the loss of equilibrium at "
                                  f"{result.equilibrium_lost_kmh:.2f} km/h)"
                                  if result.equilibrium_lost_kmh is not None else ")")
                               + ": nothing to differentiate")
    onset = result.onset
    if onset is None:
        raise NoHopfPointError(f"already unstable at {lo:g} km/h, the lower end of the range:"
                               " lower it to find the crossing")
    if onset.point is None:
        raise NoHopfPointError(f"the crossing at {onset.speed_kmh:.2f} km/h has no Hopf point "
                               f"to differentiate ({onset.criticality}: {onset.note})")
    return onset.point
