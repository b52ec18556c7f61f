"""The bifurcation diagram of a vehicle: the equilibrium branch with its stability,
every limit-cycle branch born at a Hopf point of the speed range, and the nonlinear
critical speed.

- The equilibrium branch: the one the critical-speed search follows
  (:mod:`railhunt.linear.branch`), drawn from its equilibria, a speed grid and the Hopf
  points, refined where it moves fast; stable where no eigenvalue's real part is
  positive beyond round-off; it ends where the search says it does (at the fold).
- The Hopf points: those the critical-speed search refines (:mod:`railhunt.linear.hopf`),
  every sub-, supercritical or degenerate crossing of every interval, told as the
  search tells it (a degenerate one, ``l1 = 0``, has no nonlinear terms near it, as
  with linear creep: no branch of cycles is born there).
- The cycles: one branch from each Hopf point (:mod:`railhunt.nonlinear.cycles`), unless an
  earlier branch already ended on it. With tread contact a branch stops where a
  wheelset leaves the flange clearance (``|y_wij(t)| > delta`` somewhere on the
  orbit): the tread-contact model no longer holds there. With kernels whose
  ``contact`` is ``flange`` it goes on to ``max_size`` times the clearance, the
  orbits solved by shooting with the flow's steps landing on the flange surfaces
  (:mod:`railhunt.nonlinear.shooting`; collocation loses its accuracy at the kink).
- The nonlinear critical speed (docs/model.md): the lowest speed with a stable cycle
  on any branch; where no stable cycle is reached, None and why.

Everything is in kernel units inside (m/s); results are in km/h and metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from railhunt.linear import branch as eqbranch
from railhunt.linear.analysis import Workspace
from railhunt.linear.hopf import DEGENERATE, SUBCRITICAL, SUPERCRITICAL, Crossing
from railhunt.linear.result import CriticalResult
from railhunt.model import kernels, worksize
from railhunt.model.params import KMH, Parameters
from railhunt.nonlinear import continuation, cycles, timedomain
from railhunt.nonlinear.collocation import DEGREE, INTERVALS, Mesh
from railhunt.wheelrail import vehicle

#: the equilibrium branch's speed grid step (km/h); the march's equilibria and the Hopf
#: points are added to it
EQUILIBRIUM_STEP = eqbranch.EQUILIBRIUM_STEP
#: a branch that ends within this of a Hopf point (km/h) has reached it
SAME_HOPF_KMH = 1.0
#: with flange contact, stop at this many clearances of lateral amplitude
FLANGE_SIZE = 10.0
LEADING = "y_w11"

#: ``max_real_roundoff``: the round-off of the real parts there; ``stable`` is 1 where
#: ``max_real`` is at most that
EQUILIBRIA_COLUMNS = ["speed_kmh", "y_w11_m", "max_real", "max_real_roundoff", "stable",
                      "flags"]
CYCLES_COLUMNS = ["branch", "speed_kmh", "period_s", "amplitude_m", "y_w11_max_m",
                  "y_w11_min_m", "lateral_peak_m", "stable", "unstable_multipliers",
                  "max_multiplier", "trivial_multiplier_error", "stability_reliable",
                  "special"]


@dataclass(frozen=True)
class EquilibriumPoint:
    """A point of the equilibrium branch: ``y`` the leading wheelset's displacement (m),
    ``max_real`` the largest real part (1/s), ``tolerance`` its round-off there."""

    speed_kmh: float
    y: float
    max_real: float
    flags: tuple[str, ...]
    tolerance: float = 0.0

    @property
    def stable(self) -> bool:
        """No eigenvalue beyond round-off to the right of the imaginary axis (the
        equilibrium at a Hopf point or at the fold is on the stable part's boundary)."""
        return self.max_real <= self.tolerance


@dataclass
class Diagram:
    """The diagram of one case (see module doc).

    Attributes:
        ramp: a place for the ramp cross-check's result (a dict, set by whoever runs
            it), written beside the continuation's in :meth:`as_dict` and drawn in the
            plot as a vertical line at its ``speed_kmh``.
    """

    k: kernels.Kernels
    params: Parameters
    speed_range: tuple[float, float]
    search: CriticalResult
    equilibria: list[EquilibriumPoint]
    equilibrium_end: str
    hopf: list[Crossing]
    branches: list[cycles.Branch]
    branch_of_hopf: list[int | None]
    mesh: Mesh
    ramp: dict | None = None
    lowest: cycles.LowestStable = field(init=False)
    #: the lowest stable cycle where it lies above the eigenvalue Vcr (the equilibrium is
    #: unstable there already): then not the nonlinear critical speed, which is at most
    #: the eigenvalue Vcr (model.md, "Hopf points"), and :attr:`lowest` is empty
    above_eigenvalue_vcr: cycles.LowestStable | None = field(init=False, default=None)

    def __post_init__(self):
        self.lowest = cycles.lowest_stable(self.branches)
        eig = self.search.vcr_kmh
        if self.lowest.V is not None and eig is not None and self.lowest.V / KMH > eig + 1e-6:
            self.above_eigenvalue_vcr = self.lowest
            self.lowest = cycles.LowestStable(None)

    @property
    def delta(self) -> float:
        return float(self.params.values["delta"])

    @property
    def contact(self) -> str:
        return self.k.contact

    @property
    def nonlinear_vcr_kmh(self) -> float | None:
        return None if self.lowest.V is None else self.lowest.V / KMH

    @property
    def eigenvalue_vcr_kmh(self) -> float | None:
        return self.search.vcr_kmh

    def amplitude_at_eigenvalue_vcr(self) -> float | None:
        v = self.eigenvalue_vcr_kmh
        return None if v is None else cycles.stable_amplitude_at(self.branches, v * KMH)

    def nonlinear_note(self) -> str:
        if self.lowest.V is not None:
            text = {cycles.FOLD: "the fold of a limit-cycle branch",
                    "hopf": "a supercritical Hopf point",
                    "branch stop": "where a stable part of a branch stops: an upper bound "
                                   "(the branch could not be followed further)",
                    "point": "a continuation point"}[self.lowest.at]
            shaky = [p for b in self.branches for p in b.points
                     if p.stable and not p.reliable and p.V < self.lowest.V]
            if shaky:
                text += (f"; an upper bound: {len(shaky)} cycles below it have multipliers "
                         "too inaccurate to decide their stability (refine --intervals)")
            return text
        above = self.above_eigenvalue_vcr
        if above is not None:
            return (f"the lowest stable cycle found, at {above.V / KMH:.2f} km/h (branch "
                    f"{above.branch + 1}), lies above the eigenvalue Vcr, where the equilibrium "
                    "is already unstable; no stable cycle was decided on the branch born at "
                    "the onset (refine --intervals)")
        if not self.branches:
            degenerate = [c for c in self.hopf if c.criticality == DEGENERATE]
            if degenerate:
                where = ", ".join(f"{c.speed_kmh:.2f}" for c in degenerate)
                return (f"the Hopf point{'s' if len(degenerate) > 1 else ''} at {where} km/h "
                        f"{'are' if len(degenerate) > 1 else 'is'} degenerate (l1 = 0): the "
                        "model has no nonlinear terms there, so no limit cycles are born")
            return "no Hopf point in the speed range"
        return "no branch reached a stable cycle before it stopped (see each branch's stop)"

    # --- output ----------------------------------------------------------------------

    def equilibrium_rows(self) -> list[dict]:
        return [{"speed_kmh": f"{e.speed_kmh:.6f}", "y_w11_m": f"{e.y:.9e}",
                 "max_real": f"{e.max_real:.9e}", "max_real_roundoff": f"{e.tolerance:.3e}",
                 "stable": int(e.stable),
                 "flags": " ".join(e.flags)} for e in self.equilibria]

    def cycle_rows(self) -> list[dict]:
        idx = self.k.state_names.index(LEADING)
        rows = []
        for bi, br in enumerate(self.branches):
            for pt in br.points:
                y = pt.orbit.sample()[:, idx]
                rows.append({
                    "branch": bi + 1, "speed_kmh": f"{pt.V / KMH:.6f}",
                    "period_s": f"{pt.T:.9e}", "amplitude_m": f"{pt.amplitude:.9e}",
                    "y_w11_max_m": f"{y.max():.9e}", "y_w11_min_m": f"{y.min():.9e}",
                    "lateral_peak_m": f"{pt.peak:.9e}",
                    # undecided (empty) where the multipliers are too inaccurate
                    "stable": int(pt.stable) if pt.reliable else "",
                    "unstable_multipliers": pt.unstable_count,
                    "max_multiplier": f"{pt.max_multiplier:.9e}",
                    "trivial_multiplier_error": f"{pt.trivial_error:.3e}",
                    "stability_reliable": int(pt.reliable),
                    "special": pt.special})
        return rows

    def _special(self, pt: cycles.CyclePoint, bi: int) -> dict:
        return {"branch": bi + 1, "speed_kmh": round(pt.V / KMH, 6), "period_s": pt.T,
                "amplitude_m": pt.amplitude,
                "located": _located(pt)}

    def as_dict(self) -> dict:
        man = kernels.manifest()
        entry = man["modules"].get(self.k.name, {})
        branches = []
        for bi, br in enumerate(self.branches):
            pts = [p for p in br.points if p.special in ("", cycles.FOLD)]
            branches.append({
                "branch": bi + 1, "from_hopf_kmh": round(br.start.V / KMH, 6),
                "points": len(br.points),
                "speed_kmh": [round(min(p.V for p in pts) / KMH, 6),
                              round(max(p.V for p in pts) / KMH, 6)] if pts else None,
                "stable_points": sum(p.stable and p.reliable for p in pts),
                "unreliable_points": sum(not p.reliable for p in pts),
                "stop": br.stop, "stop_reason": br.reason,
                "stop_speed_kmh": None if br.stop_V is None else round(br.stop_V / KMH, 6)})
        low = self.lowest
        specials = [(self._special(p, bi), p.special) for bi, b in enumerate(self.branches)
                    for p in b.points if p.special]
        amp_eig = self.amplitude_at_eigenvalue_vcr()
        return {
            "model": {"dof": self.k.dof, "creep": self.k.creep,
                      "equations": self.k.equations, "contact": self.contact,
                      "module": self.k.name},
            "parameters": self.params.as_dict(),
            "assumed_parameters": self.params.assumed(),
            "hashes": {"source_hash": man.get("source_hash"), "module_sha256": entry.get("sha256")},
            "speed_range_kmh": list(self.speed_range),
            "mesh": {"intervals": self.mesh.N, "degree": self.mesh.m},
            "eigenvalue_vcr_kmh": None if self.eigenvalue_vcr_kmh is None
            else round(self.eigenvalue_vcr_kmh, 6),
            "nonlinear_vcr_kmh": None if low.V is None else round(low.V / KMH, 6),
            "nonlinear_vcr_at": low.at or None,
            "nonlinear_vcr_note": self.nonlinear_note(),
            "amplitude_at_nonlinear_vcr_m": low.amplitude,
            "amplitude_at_eigenvalue_vcr_m": amp_eig,
            "hopf_points": [{**c.as_dict(), "branch": None if b is None else b + 1}
                            for c, b in zip(self.hopf, self.branch_of_hopf)],
            "folds": [s for s, kind in specials if kind == cycles.FOLD],
            "period_doublings": [s for s, kind in specials if kind == cycles.PERIOD_DOUBLING],
            "tori": [s for s, kind in specials if kind == cycles.TORUS],
            "branches": branches,
            "equilibrium_branch": {"points": len(self.equilibria), "end": self.equilibrium_end,
                                   "end_kmh": None if self.search.equilibrium_lost_kmh is None
                                   else round(self.search.equilibrium_lost_kmh, 6),
                                   "end_cause": self.search.loss_cause},
            "flange_clearance_m": self.delta,
            "ramp": self.ramp,
        }

    def summary(self) -> str:
        d = self.as_dict()
        v = self.params.values
        eqs = "" if self.k.equations == "paper" else f", {self.k.equations} equations"
        lines = [f"{self.k.dof}-DOF, {self.k.creep} creep{self.params.friction_text()}{eqs}, "
                 f"{self.contact} contact, "
                 f"R = {v['R']:g} m, phise = {v['phise']:g} rad"]
        if self.contact == "profile" and self.params.profile is not None:
            lines.append("  " + self.params.contact_line())
        eig = self.eigenvalue_vcr_kmh
        lines.append(f"  eigenvalue Vcr   {'none in the range' if eig is None else f'{eig:.2f} km/h'}")
        nl = self.nonlinear_vcr_kmh
        if nl is None:
            lines.append(f"  nonlinear Vcr    not found: {self.nonlinear_note()}")
        else:
            lines.append(f"  nonlinear Vcr    {nl:.2f} km/h, at {self.nonlinear_note()}; "
                         f"amplitude of y_w11 there {1e3 * (self.lowest.amplitude or 0):.3f} mm")
        amp = d["amplitude_at_eigenvalue_vcr_m"]
        if eig is not None:
            lines.append("  stable cycle at the eigenvalue Vcr: " +
                         ("none" if amp is None else f"amplitude of y_w11 {1e3 * amp:.3f} mm"))
        for c, b in zip(self.hopf, self.branch_of_hopf):
            lines.append(f"  Hopf point {c.speed_kmh:.4f} km/h, {c.criticality} (l1 = "
                         f"{c.l1:.4g})" + (f": branch {b + 1}" if b is not None else "")
                         + (f"; {c.note}" if c.criticality == DEGENERATE and c.note else ""))
        for i, br in enumerate(d["branches"]):
            rng = br["speed_kmh"]
            span = f"{rng[0]:.2f} to {rng[1]:.2f} km/h" if rng else "no points"
            stop = "" if br["stop_speed_kmh"] is None else f" at {br['stop_speed_kmh']:.2f} km/h"
            bad = br["unreliable_points"]
            hint = (", where a wheelset grazes the flange" if self.contact == "flange"
                    else "; refine --intervals")
            shaky = (f", {bad} undecided (multipliers too inaccurate to decide stability: "
                     f"|mu_trivial - 1| > {cycles.RELIABLE:g}{hint})" if bad else "")
            lines.append(f"  branch {i + 1} from {br['from_hopf_kmh']:.2f} km/h: {br['points']} "
                         f"points, {span}, {br['stable_points']} stable{shaky}; "
                         f"stopped{stop}: {br['stop_reason']}")
        for kind, word in (("folds", "fold"), ("period_doublings", "period doubling"),
                           ("tori", "torus bifurcation")):
            for s in d[kind]:
                lines.append(f"  {word} on branch {s['branch']}: "
                             f"{s['speed_kmh']:.4f} km/h, amplitude {1e3 * s['amplitude_m']:.3f} mm")
        lines.append(f"  equilibrium branch: {self.equilibrium_end}")
        if self.ramp is not None:
            from railhunt.nonlinear import rampcheck
            lines.append(rampcheck.summary(self.ramp))
        return "\n".join(lines)


def _located(pt: cycles.CyclePoint) -> str:
    if pt.special == cycles.FOLD and pt.note == cycles.CORNER:
        return ("a corner of the branch (a non-smooth fold: no step along the tangent "
                "converges past it): the last point before the corner")
    if pt.special == cycles.FOLD:
        return "secant method on the branch's tangent"
    return "linear interpolation of the multiplier between two points"


# --- computation ----------------------------------------------------------------------

def equilibrium_branch(tracer, result: CriticalResult, extra_speeds=()
                       ) -> tuple[list[EquilibriumPoint], str]:
    """The branch the search ``result`` followed (``tracer``: its tracer), drawn
    (:func:`railhunt.linear.branch.sampled`), and where it ends, in words."""
    idx = tracer.ws.k.state_names.index(LEADING)
    out = [EquilibriumPoint(pt.speed_kmh, float(pt.equilibrium.x[idx]), pt.max_real,
                            pt.flags, pt.tolerance)
           for pt in eqbranch.sampled(tracer, result, extra_speeds)]
    return out, eqbranch.end_text(result)


def hopf_points(result: CriticalResult) -> list[Crossing]:
    """The refined sub-, supercritical and degenerate crossings of every interval, by
    speed (the Hopf points the search reports)."""
    out = []
    for iv in result.intervals:
        for c in (iv.onset, iv.end):
            if c is not None and c.refined and c.criticality in (SUBCRITICAL, SUPERCRITICAL,
                                                                  DEGENERATE):
                out.append(c)
    return sorted(out, key=lambda c: c.speed_kmh)


def hopf_speeds(result: CriticalResult) -> list[float]:
    """The speeds (km/h) of every crossing of a complex pair, refined or not: the
    equilibrium's Hopf points, where a branch can end (not where a wheelset meets the
    flange and the eigenvalues jump across the axis, nor a real eigenvalue's)."""
    return sorted(c.speed_kmh for iv in result.intervals for c in (iv.onset, iv.end)
                  if c is not None and c.omega is not None)


def options(k: kernels.Kernels, params: Parameters, speed_range, omega: float,
            mesh: Mesh, hopf_kmh=None) -> cycles.Options:
    """The continuation's scales and bounds for the vehicle: coordinates by the flange
    clearance, rates by the clearance times the Hopf frequency, speed by 10 km/h;
    ``hopf_kmh`` the equilibrium's Hopf points (km/h; None: not known), which a branch
    that returns to the equilibrium within ``SAME_HOPF_KMH`` of one has reached."""
    ws = Workspace(k)
    delta = float(params.values["delta"])
    nc = k.n_coords
    scale = np.concatenate([np.full(nc, delta), np.full(nc, delta * omega)])
    flange = k.contact == "flange"
    limit, reason = delta, (
        f"a wheelset leaves the flange clearance (|y| > delta = {1e3 * delta:g} mm): tread "
        "contact no longer holds there, so the branch stops (flange contact is needed to "
        "follow it)")
    if k.contact == "profile":  # the flange is in the profiles; the table has its range
        reach = vehicle.lateral_edge(params, k.contact)[0]
        limit, reason = reach, (
            f"a wheelset leaves the contact table (|y| > {1e3 * reach:g} mm), where its "
            "wheel climbs the flange: outside the model, so the branch stops")
    return cycles.Options(
        (speed_range[0] * KMH, speed_range[1] * KMH), scale, speed_scale=10 * KMH,
        amplitude_index=k.state_names.index(LEADING), limit_indices=tuple(int(i) for i in ws.lateral),
        limit=None if flange else limit,
        limit_reason=reason,
        max_size=FLANGE_SIZE, mesh=mesh,
        corrector=cycles.SHOOTING if flange else cycles.COLLOCATION,
        surfaces=tuple(timedomain.flange_surfaces(ws, params.vector(0.0))) if flange else (),
        hopf_speeds=None if hopf_kmh is None else tuple(v * KMH for v in hopf_kmh),
        hopf_tol=SAME_HOPF_KMH * KMH,
        surface_reason="a flange contact starts or ends")


def check_mesh(dof: int, intervals: int, degree: int, label: str = "mesh") -> None:
    """Refuse a collocation mesh whose diagram would not fit in memory (``label``
    names it: ``--intervals`` on the command line).

    Raises:
        ParameterError: the mesh has more intervals than fit (the message gives the
            most that do at its degree).
    """
    per = worksize.collocation_interval_bytes(dof, degree)
    worksize.check_memory(intervals, per, f"{label} {intervals} (degree {degree}) gives",
                          f"collocation intervals for the {dof}-DOF model",
                          f"use {label} {worksize.most(per)} or fewer (or a lower degree)",
                          arg=label)


def diagram(k: kernels.Kernels, params: Parameters, speed_range: tuple[float, float],
            result: CriticalResult, mesh: Mesh | None = None, tracer=None,
            progress=None, max_points: int | None = None) -> Diagram:
    """The bifurcation diagram of the model ``k`` (see module doc).

    Args:
        k: the kernels (tread or flange contact).
        params: the parameters.
        speed_range: (low, high) in km/h, checked.
        result: the critical-speed search of the same model (its Hopf points, and the
            equilibrium branch it followed).
        mesh: the collocation mesh (default :data:`INTERVALS` intervals of degree
            :data:`DEGREE`).
        tracer: the search's tracer (:func:`railhunt.linear.search.traced_search`), whose
            equilibria the branch is drawn from; None: the search is run again for it.
        progress: called with a line of text as each stage starts (None: silent).
        max_points: each branch stops after this many points (None: the
            continuation's own bound, :data:`railhunt.nonlinear.cycles.MAX_POINTS`).

    Raises:
        ParameterError: a mesh too large to fit in memory (:func:`check_mesh`).
    """
    mesh = mesh or Mesh.uniform(INTERVALS, DEGREE)
    check_mesh(k.dof, mesh.N, mesh.m)
    say = progress or (lambda text: None)
    hopf = hopf_points(result)
    pairs = hopf_speeds(result)
    say(f"the equilibrium branch, {speed_range[0]:g} to {speed_range[1]:g} km/h")
    if tracer is None:
        from railhunt.linear.search import traced_search
        result, tracer = traced_search(k.dof, k.creep, params, tuple(speed_range),
                                       k.equations, contact=k.contact)
    eq, eq_end = equilibrium_branch(tracer, result, [c.speed_kmh for c in hopf])
    branches: list[cycles.Branch] = []
    of_hopf: list[int | None] = [None] * len(hopf)
    for i, c in enumerate(hopf):
        if of_hopf[i] is not None or c.criticality == DEGENERATE:
            continue  # (no cycles are born at a degenerate Hopf point)
        pt = c.point
        say(f"the limit cycles born at the Hopf point at {pt.speed_kmh:.2f} km/h (branch "
            f"{len(branches) + 1}, by {'shooting' if k.contact == 'flange' else 'collocation'})")
        start = cycles.HopfStart(pt.speed_kmh * KMH, pt.omega, pt.x, pt.q, float(c.l1),
                                 f"{pt.speed_kmh:.2f} km/h")
        opt = options(k, params, speed_range, pt.omega, mesh, pairs)
        if max_points is not None:
            opt = replace(opt, max_points=max_points)
        br = continuation.follow(k, params.vector(pt.speed_kmh * KMH), start, opt)
        branches.append(br)
        of_hopf[i] = len(branches) - 1
        if br.stop == cycles.STOP_HOPF and br.stop_V is not None:
            for j, other in enumerate(hopf):
                if of_hopf[j] is None and abs(other.speed_kmh - br.stop_V / KMH) <= SAME_HOPF_KMH:
                    of_hopf[j] = len(branches) - 1
    return Diagram(k, params, tuple(speed_range), result, eq, eq_end, hopf, branches, of_hopf,
                   mesh)


def compute(dof: int, creep: str, params: Parameters, speed_range: tuple[float, float],
            equations: str = "paper", mesh: Mesh | None = None,
            contact: str = "tread", progress=None, max_points: int | None = None) -> Diagram:
    """The search and the diagram of one model (arguments taken as checked;
    ``progress``: called with a line of text as each stage starts; ``max_points``: as
    :func:`diagram`'s)."""
    from railhunt.linear.search import traced_search
    params = vehicle.for_contact(params, contact)
    if mesh is not None:
        check_mesh(dof, mesh.N, mesh.m)  # before the search
    if progress is not None:
        progress(f"the critical-speed search for the Hopf points of the {dof}-DOF model")
    result, tracer = traced_search(dof, creep, params, speed_range, equations, contact=contact)
    return diagram(kernels.load(dof, creep, equations, contact), params, speed_range, result,
                   mesh, tracer, progress, max_points)
