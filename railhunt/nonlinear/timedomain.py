"""The vehicle in the time domain: the response from the equilibrium to a disturbance,
at a constant speed or on a speed ramp ``V(t) = V0 + rate t``.

The integrator is :mod:`railhunt.nonlinear.integrate`; this module sets it up for a model (any
:class:`~railhunt.model.kernels.Kernels`, tread or flange contact): the start from the
equilibrium at the start speed plus a disturbance of named states, the switching
surfaces ``y_wij = +-delta`` of every wheelset (the flange contact boundary: a kink of
``f`` with flange contact, a validity limit with tread contact) and the blow-up limit
``|y_wij| > 10 delta``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from railhunt.linear import branch
from railhunt.linear.analysis import Equilibrium, EquilibriumError, Workspace
from railhunt.model import worksize
from railhunt.model.inputs import MAX_SPEED_KMH, MIN_SPEED_KMH, SPEED_RANGE, speed_bound
from railhunt.model.kernels import Kernels
from railhunt.model.params import KMH, ParameterError, Parameters
from railhunt.nonlinear import integrate
from railhunt.wheelrail import vehicle

#: a wheelset beyond this many flange clearances ends a run as blown up
BLOWUP_CLEARANCES = 10.0
DEFAULT_RTOL, DEFAULT_ATOL = 1e-6, 1e-9
#: the default output interval (s): 80 samples a period of 2.5 Hz hunting
DEFAULT_DT = 0.005


@dataclass
class Simulation:
    """A time-domain run.

    Attributes:
        t: sample times (s).
        speed_kmh: the speed at each sample.
        x: the state at each sample (rows), states as ``k.state_names``.
        run: the integrator's :class:`~railhunt.nonlinear.integrate.Run`.
        start: the equilibrium at the start speed (None for a run from a given state
            at a speed above the end of the equilibrium branch).
        x0: the initial state (equilibrium plus disturbance).
        disturbance: the states disturbed and by how much.
    """

    k: Kernels
    params: Parameters
    t: np.ndarray
    speed_kmh: np.ndarray
    x: np.ndarray
    run: integrate.Run
    start: Equilibrium | None
    x0: np.ndarray
    disturbance: dict
    start_kmh: float
    rate_kmh_s: float
    duration: float
    rtol: float
    atol: float
    lateral: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    delta: float = math.nan

    @property
    def blew_up(self) -> bool:
        return self.run.status in (integrate.NOT_FINITE, integrate.BEYOND_LIMIT)

    @property
    def finished(self) -> bool:
        return self.run.finished

    def ending(self) -> dict:
        """How the run ended: ``finished``, or ``blew up`` / ``stopped`` at a time with
        the reason and the state there."""
        r = self.run
        if r.finished:
            return {"status": "finished", "t": r.t_end}
        speed = self.start_kmh + self.rate_kmh_s * r.t_end
        reason = r.message
        if r.status == integrate.BEYOND_LIMIT:
            i = int(np.argmax(np.abs(r.x_end[self.lateral])))
            reason = (f"{self.k.state_names[self.lateral[i]]} = "
                      f"{r.x_end[self.lateral[i]] * 1e3:.4g} mm, beyond "
                      f"{BLOWUP_CLEARANCES:g} flange clearances "
                      f"({BLOWUP_CLEARANCES * self.delta * 1e3:.4g} mm)")
        return {"status": "blew up" if self.blew_up else "stopped", "t": r.t_end,
                "speed_kmh": speed, "reason": reason,
                "state": dict(zip(self.k.state_names, map(float, r.x_end)))}

    def beyond_at_start(self) -> list[dict]:
        """The wheelsets at or beyond their flange clearance (``|y| >= delta``) in the
        initial state: in flange contact from t = 0, before any crossing (their first
        event, if any, is where they leave the clearance)."""
        out = []
        for i in self.lateral:
            y = float(self.x0[int(i)])
            if abs(y) >= self.delta:
                out.append({"state": self.k.state_names[int(i)], "y_m": y,
                            "side": "+delta" if y > 0 else "-delta"})
        return out

    def flange_crossings(self) -> list[dict]:
        """Each time a wheelset crossed its flange clearance ``|y| = delta``, with
        ``enters``: True where it went beyond it (a flange contact starts), False where
        it came back inside (the contact ends).

        A trajectory crosses each surface alternately outwards and inwards (the
        integrator lands every step that crosses one on it), so the direction follows
        from where each wheelset starts (:meth:`beyond_at_start`) and the crossings
        before."""
        beyond = {int(i): (abs(float(self.x0[int(i)])) >= self.delta) for i in self.lateral}
        out = []
        for t, j in self.run.events:
            j = int(j)
            i = int(self.lateral[j // 2])
            enters = not beyond[i]
            beyond[i] = enters
            out.append({"t": float(t), "state": self.k.state_names[i],
                        "side": "+delta" if j % 2 == 0 else "-delta", "enters": enters})
        return out

    def flange_contacts(self) -> list[dict]:
        """Each flange contact that started during the run: the crossings where a
        wheelset went beyond its clearance (one per contact; its end is not counted)."""
        return [c for c in self.flange_crossings() if c["enters"]]

    def max_abs_lateral(self) -> dict[str, float]:
        """The largest ``|y_wij|`` (m) of each wheelset over the samples and the run's
        last state (where a run blows up between samples, its last state is the
        largest)."""
        lat = np.abs(np.vstack([self.x[:, self.lateral].reshape(-1, len(self.lateral)),
                                self.run.x_end[self.lateral][None, :]]))
        return {self.k.state_names[i]: float(lat[:, j].max())
                for j, i in enumerate(self.lateral)}


def flange_surfaces(ws: Workspace, p: np.ndarray) -> list[tuple[int, float]]:
    """The switching surfaces ``y_wij = +delta`` and ``-delta`` of every wheelset, in
    that order per wheelset."""
    delta = float(p[ws.delta_index])
    return [(int(i), s * delta) for i in ws.lateral for s in (1.0, -1.0)]


def start_equilibrium(ws: Workspace, params: Parameters, speed_kmh: float,
                      from_kmh: float = SPEED_RANGE[0]) -> Equilibrium:
    """The equilibrium at ``speed_kmh`` on the branch every command follows: continued
    up from ``from_kmh`` (the low end of the speed range) by the critical-speed search's
    march (:func:`railhunt.linear.branch.equilibrium_at`), so a run starts where
    ``critical`` and ``bifurcation`` put the equilibrium at that speed.

    Raises:
        EquilibriumError: no equilibrium there (a
            :class:`~railhunt.linear.branch.BranchEndError` where the branch ends below
            ``speed_kmh``, saying where).
    """
    return branch.equilibrium_at(ws, params, speed_kmh, min(from_kmh, speed_kmh))


def disturbance_vector(k: Kernels, disturb: dict[str, float]) -> np.ndarray:
    """The state offsets of ``{name: value}`` (names of ``k.state_names``, SI units).

    Raises:
        ParameterError: an unknown name or a value that is not finite.
    """
    dx = np.zeros(k.n_states)
    for name, value in disturb.items():
        if name not in k.state_names:
            raise ParameterError(f"--disturb {name}: not a state of the {k.dof}-DOF model; "
                                 f"choose from {', '.join(k.state_names)}")
        if not math.isfinite(value):
            raise ParameterError(f"--disturb {name}={value}: not a finite number")
        dx[k.state_names.index(name)] += value
    return dx


def check_run(speed_kmh: float, duration: float, rate_kmh_s: float = 0.0) -> None:
    """The speed stays within ``MIN_SPEED_KMH`` to ``MAX_SPEED_KMH``
    (:mod:`railhunt.model.inputs`) and the duration is positive.

    Raises:
        ParameterError: naming the option.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ParameterError(f"--duration must be a positive number of seconds, got {duration:g}")
    if not MIN_SPEED_KMH <= speed_kmh <= MAX_SPEED_KMH:
        raise ParameterError(f"the start speed is {speed_kmh:g} km/h: {speed_bound(speed_kmh)}")
    end = speed_kmh + rate_kmh_s * duration
    if not MIN_SPEED_KMH - 1e-9 <= end <= MAX_SPEED_KMH + 1e-9:
        raise ParameterError(f"the speed would reach {end:g} km/h: {speed_bound(end)}")


def check_rows(dof: int, duration: float, dt: float) -> None:
    """Refuse a run whose output rows (``duration / dt``, each the time, the speed and
    every state) would not fit in memory, before anything is integrated.

    Raises:
        ParameterError: the rows would not fit.
    """
    worksize.check_memory(duration / dt, worksize.simulation_row_bytes(dof),
                          f"--duration {duration:g} s at --dt {dt:g} s gives",
                          f"output rows of the {dof}-DOF model",
                          "choose a larger --dt or a shorter --duration")


def simulate(k: Kernels, params: Parameters, speed_kmh: float, duration: float,
             disturb: dict[str, float] | None = None, rate_kmh_s: float = 0.0,
             dt: float = DEFAULT_DT, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
             x0: np.ndarray | None = None, start: Equilibrium | None = None,
             h0: float = 0.0, from_kmh: float = SPEED_RANGE[0]) -> Simulation:
    """The response from the equilibrium at ``speed_kmh`` plus ``disturb``.

    Args:
        k: the model's kernels (tread or flange contact).
        params: parameters.
        speed_kmh: the speed at t = 0.
        duration: simulated time (s).
        disturb: ``{state name: offset}`` added to the equilibrium (m, rad, m/s, rad/s).
        rate_kmh_s: the speed's rate of change (km/h per s): ``V(t) = V0 + rate t``.
        dt: output interval (s).
        rtol, atol: the integrator's tolerances.
        x0: start from this state instead of the equilibrium (the disturbance is added).
        start: the equilibrium at ``speed_kmh`` if already known.
        h0: the first step (0: chosen).
        from_kmh: where the equilibrium branch is followed from up to ``speed_kmh`` (the
            low end of the speed range; :func:`start_equilibrium`).

    Raises:
        ParameterError: a bad disturbance, duration or speed, or more output rows
            than fit in memory.
        EquilibriumError: no equilibrium at the start speed.
    """
    disturb = dict(disturb or {})
    check_run(speed_kmh, duration, rate_kmh_s)
    if not (dt > 0 and math.isfinite(dt)):
        raise ParameterError(f"--dt must be a positive number of seconds, got {dt:g}")
    if not (0 < rtol < 1):
        raise ParameterError(f"--rtol must lie between 0 and 1, got {rtol:g}")
    check_rows(k.dof, duration, dt)
    dx = disturbance_vector(k, disturb)
    params = vehicle.for_contact(params, k.contact)
    ws = Workspace(k)
    p = params.vector(speed_kmh * KMH)
    if start is None and x0 is None:
        start = start_equilibrium(ws, params, speed_kmh, from_kmh)
    elif start is None:  # the equilibrium is only recorded: a run from x0 needs none
        try:
            start = start_equilibrium(ws, params, speed_kmh, from_kmh)
        except EquilibriumError:
            start = None
    base = start.x if x0 is None else np.asarray(x0, dtype=float)
    x_init = base + dx
    delta = float(p[ws.delta_index])
    run = advance(ws, params, x_init, speed_kmh, duration, rate_kmh_s, dt, rtol, atol, h0)
    return Simulation(k, params, run.t, speed_kmh + rate_kmh_s * run.t, run.x, run, start,
                      x_init, disturb, speed_kmh, rate_kmh_s, duration, rtol, atol,
                      ws.lateral, delta)


def advance(ws: Workspace, params: Parameters, x: np.ndarray, speed_kmh: float,
            duration: float, rate_kmh_s: float = 0.0, dt: float = DEFAULT_DT,
            rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
            h0: float = 0.0) -> integrate.Run:
    """Integrate from the state ``x`` at ``speed_kmh`` (t = 0) for ``duration`` s, the
    speed changing at ``rate_kmh_s``, sampled every ``dt``, with the flange surfaces and
    the blow-up limit of the model."""
    p = params.vector(speed_kmh * KMH)
    delta = float(p[ws.delta_index])
    times = integrate.sample_times(0.0, duration, dt)
    surfaces = flange_surfaces(ws, p)
    # in pieces of CHUNK_S simulated seconds: the compiled loop does not see signals, so
    # Ctrl-C and SIGTERM take effect between pieces (milliseconds apart)
    edges = np.append(np.arange(0.0, duration, CHUNK_S), duration)
    runs = []
    for i, (t0, t1) in enumerate(zip(edges[:-1], edges[1:])):
        inside = (times >= t0) & (times <= t1) if i == 0 else (times > t0) & (times <= t1)
        p0 = params.vector((speed_kmh + rate_kmh_s * t0) * KMH)
        run = integrate.integrate(ws.k.residual, x, p0, (float(t0), float(t1)),
                                  times[inside], rtol=rtol, atol=atol, rate=rate_kmh_s * KMH,
                                  surfaces=surfaces, limit_index=ws.lateral,
                                  limit=BLOWUP_CLEARANCES * delta, h0=h0)
        runs.append(run)
        if not run.finished:
            break
        x, h0 = run.x_end, run.h_next
    return _joined(runs)


#: simulated seconds integrated in one compiled call (see :func:`advance`)
CHUNK_S = 2.0


def _joined(runs: list) -> integrate.Run:
    """One run of consecutive pieces: samples and events end to end, statistics summed."""
    if len(runs) == 1:
        return runs[0]
    last = runs[-1]
    stats = {key: sum(r.stats[key] for r in runs) for key in last.stats}
    return dataclasses.replace(last, t=np.concatenate([r.t for r in runs]),
                               x=np.concatenate([r.x for r in runs]),
                               events=np.concatenate([r.events for r in runs]), stats=stats)
