"""What a critical speed search found, and how it is told: status, summary, JSON.

A result says what the model can and cannot tell:

- each interval of instability has a **kind**: ``hunting`` when a complex pair of
  eigenvalues crosses (an oscillation grows: hunting of the bogies or of the car body)
  or ``divergence`` when a real eigenvalue crosses (the equilibrium drifts away
  without oscillating: not hunting);
- the validity **flags** of the equilibria (``flange``, ``saturated``) with the lowest
  speed analysed at which each appears (``first_flagged_kmh``) and those raised at
  every speed analysed (``flags_throughout``);
- the **status**: ``outside-model`` when, with tread contact, a wheelset is beyond the
  flange clearance at every speed analysed (the tread-contact equations never hold, so
  whatever the eigenvalues say is not about the vehicle; with flange contact the flange
  force is part of the model and this status does not apply), else ``unstable``,
  ``unstable-below-range``, ``stable`` or ``no-equilibrium``;
- where the equilibrium branch ends, what was observed there and, only where the
  state shows it, why (saturated creep at the last equilibrium).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from railhunt.linear.analysis import FLAG_FLANGE, SATURATION_BETA
from railhunt.linear.hopf import OMEGA_DIGITS, SPEED_DIGITS, Crossing, shown_l1
from railhunt.model.params import Parameters

HUNTING = "hunting"
DIVERGENCE = "divergence"
#: Hz: a rightmost eigenvalue with a lower frequency is real (a period of 11 days is no
#: oscillation; LAPACK returns exactly 0 for a real eigenvalue)
REAL_HZ = 1e-6
DIVERGENCE_TEXT = ("a divergence (a real eigenvalue crosses: the equilibrium drifts away "
                   "without oscillating, not hunting)")
#: a branch lost with a wheelset within this fraction of delta of its flange kink ends
#: at the kink (a non-smooth fold: the Jacobian's determinant changes sign across it)
FLANGE_FOLD_GAP = 1e-3
STATUSES = ("unstable", "unstable-below-range", "stable", "no-equilibrium", "outside-model")

FLAG_TEXT = {"flange": "a wheelset's lateral displacement exceeds the flange clearance "
                       "(tread contact invalid)",
             "saturated": "creep saturated (beta >= 3)"}
#: the flags' meaning with flange contact, where being beyond the clearance is modelled
FLAG_TEXT_FLANGE = dict(FLAG_TEXT, flange="a wheelset is in flange contact (beyond the "
                                          "flange clearance; the flange force holds it)")


#: with profile contact the flange is part of the profiles: beyond delta is modelled
FLAG_TEXT_PROFILE = dict(FLAG_TEXT, flange="a wheelset is beyond the flange clearance delta "
                                           "(with profile contact the flange is part of the "
                                           "profiles: inside the model)")


def flag_text(flag: str, contact: str = "tread") -> str:
    """What a validity flag means with the ``contact`` model."""
    return {"flange": FLAG_TEXT_FLANGE, "profile": FLAG_TEXT_PROFILE}.get(
        contact, FLAG_TEXT)[flag]


def kind_of(frequency_hz: float) -> str:
    """``hunting`` for an oscillatory crossing, ``divergence`` for a real eigenvalue."""
    return DIVERGENCE if frequency_hz < REAL_HZ else HUNTING


def _r(v: float | None) -> float | None:
    return None if v is None else round(v, 2)


@dataclass(frozen=True)
class Interval:
    """One interval of instability: from ``start_kmh`` to ``end_kmh`` (None if the
    vehicle is still unstable at the end of the range or where the equilibrium is lost),
    with the rightmost mode just above its start and its kind (``hunting`` or
    ``divergence``)."""

    start_kmh: float
    end_kmh: float | None
    frequency_hz: float
    mode: tuple[str, ...]
    mode_body: str
    flags: tuple[str, ...]
    from_range_start: bool = False
    #: the crossing at the start (None when unstable from the range start) and at the
    #: end, refined on the Hopf system where they are Hopf points
    onset: Crossing | None = None
    end: Crossing | None = None

    @property
    def kind(self) -> str:
        return kind_of(self.frequency_hz)

    @classmethod
    def from_onset(cls, cross: Crossing, mode: tuple[str, ...], mode_body: str,
                   flags: tuple[str, ...]) -> "Interval":
        """An interval starting at a refined crossing, with the mode of its Hopf point
        (still open: its end is set where the next crossing is found)."""
        pt = cross.point
        return cls(cross.speed_kmh, None, pt.frequency_hz, mode, mode_body, flags,
                   onset=cross)

    def as_dict(self) -> dict:
        return {"start_kmh": _r(self.start_kmh), "end_kmh": _r(self.end_kmh),
                "kind": self.kind,
                "frequency_hz": round(self.frequency_hz, 4), "mode": list(self.mode),
                "mode_body": self.mode_body, "flags": list(self.flags),
                "unstable_at_range_start": self.from_range_start,
                **onset_fields(self.onset),
                "onset": None if self.onset is None else self.onset.as_dict(),
                "end": None if self.end is None else self.end.as_dict()}


def onset_fields(c: Crossing | None) -> dict:
    """The Hopf point's speed, frequency, l1 and criticality of a crossing, flat."""
    return {"hopf_kmh": None if c is None or not c.refined else round(c.speed_kmh,
                                                                       SPEED_DIGITS),
            "omega": None if c is None or c.omega is None else round(c.omega, OMEGA_DIGITS),
            "l1": None if c is None else shown_l1(c.l1),
            "criticality": None if c is None else c.criticality}


def crossing_text(c: Crossing) -> str:
    """``Hopf point 353.0312456 km/h, omega = 15.3912 rad/s, subcritical (l1 = 2.1e+03)``."""
    where = (f"Hopf point {c.speed_kmh:.7f} km/h, omega = {c.omega:.4f} rad/s"
             if c.refined else f"at {c.speed_kmh:.2f} km/h")
    word = c.criticality + (f" (l1 = {c.l1:.4g})" if c.l1 is not None else "")
    return f"{where}, {word}" + (f"; {c.note}" if c.note else "")


@dataclass
class CriticalResult:
    """The outcome of a critical speed search.

    Attributes:
        vcr_kmh: the lowest speed at which the rightmost eigenvalue's real part
            becomes positive, or None if stable over the analysed range.
        frequency_hz, mode, mode_body: of the rightmost eigenvalue just above it.
        intervals: every interval of instability in the range.
        flags: validity flags at the critical speed's equilibrium.
        first_flagged_kmh: the speed at which each flag is first raised along the branch
            (refined to 0.005 km/h between the equilibria solved on either side).
        flags_throughout: the flags raised at every equilibrium solved.
        equilibrium_lost_kmh: the speed above which no equilibrium exists (or None).
        equilibrium_lost_beta: the largest creep beta at the last equilibrium there.
        equilibrium_lost_flange_gap: with flange contact, how near the last equilibrium's
            nearest wheelset is to its flange kink (``min | |y| - delta | / delta``).
        evaluations: equilibria with eigenvalues computed.
    """

    dof: int
    creep: str
    params: Parameters
    speed_range: tuple[float, float]
    equations: str = "paper"
    contact: str = "tread"
    vcr_kmh: float | None = None
    frequency_hz: float | None = None
    mode: tuple[str, ...] = ()
    mode_body: str | None = None
    intervals: list[Interval] = field(default_factory=list)
    flags: tuple[str, ...] = ()
    first_flagged_kmh: dict[str, float] = field(default_factory=dict)
    flags_throughout: tuple[str, ...] = ()
    equilibrium_lost_kmh: float | None = None
    equilibrium_lost_beta: float | None = None
    equilibrium_lost_flange_gap: float | None = None
    evaluations: int = 0
    #: only the first crossing to instability was sought (``--first``): the intervals
    #: stop at the critical speed, and nothing above it was analysed
    first_only: bool = False

    def set_intervals(self, intervals: list[Interval]) -> None:
        """The intervals, and the critical speed's fields from the first."""
        self.intervals = intervals
        if intervals:
            first = intervals[0]
            self.vcr_kmh, self.frequency_hz = first.start_kmh, first.frequency_hz
            self.mode, self.mode_body, self.flags = first.mode, first.mode_body, first.flags

    @property
    def onset(self) -> Crossing | None:
        """The crossing at the critical speed (None if there is none, or if the
        vehicle is unstable from the lower end of the range)."""
        return self.intervals[0].onset if self.intervals else None

    @property
    def kind(self) -> str | None:
        """The kind of the first instability (``hunting`` or ``divergence``), or None."""
        return self.intervals[0].kind if self.intervals else None

    @property
    def status(self) -> str:
        """``outside-model`` when, with tread contact, a wheelset is beyond the flange
        clearance at every speed analysed (never with flange contact, which models it);
        else ``unstable``; ``unstable-below-range`` when already
        unstable at the lower end of the range (Vcr is then at most ``vcr_kmh``);
        ``stable``; ``no-equilibrium`` (the branch ends before any instability)."""
        if FLAG_FLANGE in self.flags_throughout and self.contact == "tread":
            return "outside-model"
        if self.vcr_kmh is not None:
            return "unstable-below-range" if self.intervals[0].from_range_start else "unstable"
        return "no-equilibrium" if self.equilibrium_lost_kmh is not None else "stable"

    @property
    def top_kmh(self) -> float:
        """The highest speed analysed."""
        return self.equilibrium_lost_kmh or self.speed_range[1]

    @property
    def loss_cause(self) -> str | None:
        """Why the equilibrium branch ends, where the last equilibrium shows it."""
        if self.equilibrium_lost_kmh is None:
            return None
        if self.creep != "linear" and (self.equilibrium_lost_beta or 0.0) >= SATURATION_BETA:
            return "saturated creep"
        if (self.equilibrium_lost_flange_gap is not None
                and self.equilibrium_lost_flange_gap <= FLANGE_FOLD_GAP):
            return "flange contact"
        return None

    def outside_model_text(self) -> str:
        lo = self.speed_range[0]
        return (f"outside the model: at every speed analysed ({lo:.2f} to {self.top_kmh:.2f} "
                "km/h) a wheelset is beyond the flange clearance, where the tread-contact "
                "equations do not hold; what follows is the model's answer, not the "
                "vehicle's")

    def summary(self) -> str:
        """One paragraph for people."""
        lo, _ = self.speed_range
        eqs = "" if self.equations == "paper" else f", {self.equations} equations"
        eqs += "" if self.contact == "tread" else f", {self.contact} contact"
        lines = [f"{self.dof}-DOF, {self.creep} creep{self.params.friction_text()}{eqs}, "
                 f"R = {self.params.values['R']:g} m, phise = {self.params.values['phise']:g} rad:"]
        if self.contact == "profile" and self.params.profile is not None:
            lines.append("  " + self.params.contact_line())
        if self.status == "outside-model":
            lines.append("  " + self.outside_model_text())
        if self.vcr_kmh is None:
            lines.append(f"  no instability up to {self.top_kmh:.2f} km/h")
        elif self.intervals[0].from_range_start:
            lines.append(f"  already unstable at {lo:g} km/h, the lower end of the range: the "
                         "critical speed is below it"
                         + (f"; {DIVERGENCE_TEXT}" if self.kind == DIVERGENCE else ""))
        elif self.kind == DIVERGENCE:
            lines.append(f"  critical speed {self.vcr_kmh:.2f} km/h, {DIVERGENCE_TEXT}, "
                         f"{self.mode_body} mode ({', '.join(self.mode)})")
        else:
            lines.append(f"  critical speed {self.vcr_kmh:.2f} km/h, hunting, "
                         f"{self.frequency_hz:.3f} Hz, {self.mode_body} mode "
                         f"({', '.join(self.mode)})")
        for iv in self.intervals:
            if iv.end_kmh is not None:
                end = f"{iv.end_kmh:.2f} km/h"
            elif self.first_only:
                end = "an end not sought"
            elif self.equilibrium_lost_kmh is not None:
                end = "the loss of equilibrium"
            else:
                end = "the end of the range"
            lines.append(f"  unstable from {iv.start_kmh:.2f} km/h to {end}: {iv.kind}, "
                         f"{iv.mode_body}, {iv.frequency_hz:.3f} Hz"
                         + (f" [{', '.join(iv.flags)}]" if iv.flags else ""))
            for what, c in (("onset", iv.onset), ("end", iv.end)):
                if c is not None:
                    lines.append(f"    {what}: {crossing_text(c)}")
        if self.first_only and self.vcr_kmh is not None:
            lines.append(f"  only the first crossing to instability was sought (--first): "
                         f"nothing above {self.vcr_kmh:.2f} km/h was analysed")
        if self.equilibrium_lost_kmh is not None:
            cause = ""
            if self.loss_cause == "saturated creep":
                cause = (f"; creep is saturated at the last equilibrium (largest beta "
                         f"{self.equilibrium_lost_beta:.2f})")
            elif self.loss_cause == "flange contact":
                cause = ("; a wheelset meets the flange there (|y| = delta): a non-smooth "
                         "fold, the branch does not go on into flange contact")
            lines.append(f"  the equilibrium branch followed from {lo:g} km/h ends in a fold "
                         f"at {self.equilibrium_lost_kmh:.2f} km/h (no equilibrium near it "
                         f"above){cause}; higher speeds not analysed")
        for flag, v in self.first_flagged_kmh.items():
            every = " (at every speed analysed)" if flag in self.flags_throughout else ""
            lines.append(f"  from {v:.2f} km/h{every}: {flag_text(flag, self.contact)}")
        assumed = self.params.assumed()
        if assumed:
            lines.append(f"  assumed values (not in the paper): {', '.join(assumed)}")
        return "\n".join(lines)

    def as_dict(self) -> dict:
        return {
            "dof": self.dof, "creep": self.creep, "equations": self.equations,
            "contact": self.contact, "status": self.status,
            "vcr_kmh": _r(self.vcr_kmh),
            "kind": self.kind,
            "frequency_hz": None if self.frequency_hz is None else round(self.frequency_hz, 4),
            "mode": list(self.mode), "mode_body": self.mode_body,
            "intervals": [[_r(iv.start_kmh), _r(iv.end_kmh)] for iv in self.intervals],
            "interval_details": [iv.as_dict() for iv in self.intervals],
            "flags": list(self.flags),
            **onset_fields(self.onset),
            "first_flagged_kmh": {k: _r(v) for k, v in self.first_flagged_kmh.items()},
            "flags_throughout": list(self.flags_throughout),
            "equilibrium_lost_kmh": _r(self.equilibrium_lost_kmh),
            "equilibrium_lost_beta": (None if self.equilibrium_lost_beta is None
                                      else round(self.equilibrium_lost_beta, 3)),
            "equilibrium_lost_cause": self.loss_cause,
            "speed_range_kmh": list(self.speed_range),
            "params": self.params.as_dict(), "assumed": self.params.assumed(),
            # the profiles' geometry at these parameters (conicity, contact-point jumps)
            **({"contact_geometry": self.params.contact_table().describe()}
               if self.params.profile is not None else {}),
            "evaluations": self.evaluations,
            "first_only": self.first_only,
        }

