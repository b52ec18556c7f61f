"""The command ``python -m railhunt.simulate``: the response in the time domain.

The numerical work is :mod:`railhunt.nonlinear.timedomain` (and :mod:`railhunt.nonlinear.integrate`); this
module parses the arguments, writes ``DIR/simulation.csv`` and ``DIR/simulation.json``
(through temporary files, so nothing is half-written) and, with ``--plot``,
``DIR/lateral.png``. A run that blows up writes what it had, marked as such in the
JSON, and exits 1.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from railhunt import cli
from railhunt.model import kernels
from railhunt.model.inputs import MAX_SPEED_KMH, MIN_SPEED_KMH, speed_bound
from railhunt.model.params import ParameterError, to_float
from railhunt.nonlinear import integrate, ramp, timedomain
from railhunt.studies import journal
from railhunt.wheelrail import vehicle

CSV_NAME, JSON_NAME, PLOT_NAME = "simulation.csv", "simulation.json", "lateral.png"
DEFAULT_OUT = Path("results") / "simulate"
EXIT_BLEW_UP = 1


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m railhunt.simulate",
        description="The response in the time domain from the equilibrium at the start "
                    "speed plus a disturbance, at a constant speed or on a speed ramp: "
                    f"DIR/{CSV_NAME} (time, speed, every state), DIR/{JSON_NAME} and, with "
                    f"--plot, DIR/{PLOT_NAME}.")
    cli.add_model_args(ap, multiple=False)
    speed = ap.add_mutually_exclusive_group(required=True)
    speed.add_argument("--speed", metavar="KMH", help="constant speed (km/h)")
    speed.add_argument("--ramp", metavar="FROM:TO:RATE",
                       help="speed from FROM to TO km/h at RATE km/h per second (RATE > 0; "
                            "TO below FROM lowers the speed)")
    ap.add_argument("--disturb", action="append", default=[], metavar="NAME=VALUE",
                    help="add VALUE (SI: m, rad, m/s, rad/s) to state NAME of the "
                         "equilibrium (repeatable, each state once), e.g. "
                         "--disturb y_w11=0.003 --disturb y_w11_dot=0.05")
    ap.add_argument("--from", dest="start_file", metavar="CSV",
                    help=f"start from the state in the last row of CSV (a {CSV_NAME} of "
                         "this command, same model) instead of the equilibrium; "
                         "--disturb is added to it")
    ap.add_argument("--duration", metavar="S",
                    help="simulated time in seconds (required with --speed; with --ramp "
                         "at most, and by default, the ramp's time)")
    ap.add_argument("--dt", default=str(timedomain.DEFAULT_DT), metavar="S",
                    help=f"output interval in seconds (default {timedomain.DEFAULT_DT:g})")
    ap.add_argument("--rtol", default=str(timedomain.DEFAULT_RTOL),
                    help=f"relative tolerance (default {timedomain.DEFAULT_RTOL:g})")
    ap.add_argument("--atol", default=str(timedomain.DEFAULT_ATOL),
                    help=f"absolute tolerance, SI units of each state (default "
                         f"{timedomain.DEFAULT_ATOL:g})")
    cli.add_output_arg(ap, DEFAULT_OUT)
    ap.add_argument("--plot", action="store_true",
                    help=f"write DIR/{PLOT_NAME}: the wheelsets' lateral displacements against "
                         "time (and speed, for a ramp), the flange clearance drawn")
    ap.add_argument("--json", action="store_true", help=f"print DIR/{JSON_NAME} on stdout")
    return ap


def read_state(path: Path, k) -> tuple[np.ndarray, bool]:
    """The state in the last row of ``path``, a CSV with a column per state of ``k``
    (a simulation.csv of this command), and whether its model was checked.

    The columns show only the model's size; its creep, equations and contact are in
    the run's record beside it (``simulation.json``), compared with ``k``. Without the
    record they cannot be checked: a warning says so (False is returned).

    Raises:
        ParameterError: the file is missing or unreadable, has no data row, lacks a
            state of the model, holds a value that is not a finite number, or its
            record names another model or is not the record of this file.
    """
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ParameterError(f"--from {path}: cannot be read ({exc})") from None
    if len(rows) < 2:
        raise ParameterError(f"--from {path}: no data row")
    header, last = rows[0], rows[-1]
    if header[2:] != list(k.state_names):
        raise ParameterError(f"--from {path}: its columns are not the states of the "
                             f"{k.dof}-DOF model (a run of another model?)")
    sidecar = path.with_name(JSON_NAME)
    checked = sidecar.is_file()
    if checked:  # the run's own record: the same model, contact included
        try:
            doc = json.loads(sidecar.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ParameterError(f"--from {path}: its record {sidecar} cannot be read "
                                 f"({exc})") from None
        model = doc.get("model") if isinstance(doc, dict) else None
        if not isinstance(model, dict) or doc.get("samples") != len(rows) - 1:
            raise ParameterError(f"--from {path}: {sidecar} beside it is not the record of "
                                 "this file (another run's, or the file was changed)")
        for key in ("dof", "creep", "equations", "contact"):
            if model.get(key) != getattr(k, key):
                raise ParameterError(f"--from {path}: a run with {key} {model.get(key)}, "
                                     f"not {getattr(k, key)} ({sidecar})")
    else:
        print(f"warning: --from {path}: no {JSON_NAME} beside it, so its model cannot be "
              f"checked: its columns fit the {k.dof}-DOF model, but its creep, equations "
              f"and contact may not be {k.creep}, {k.equations}, {k.contact}",
              file=sys.stderr)
    x = np.empty(k.n_states)
    for i, name in enumerate(k.state_names):
        j = header.index(name)
        try:
            x[i] = float(last[j])
        except (ValueError, IndexError):
            x[i] = math.nan
        if not math.isfinite(x[i]):
            raise ParameterError(f"--from {path}: {name} in the last row is not a finite "
                                 "number")
    return x, checked


def parse_ramp(text: str) -> tuple[float, float, float]:
    """``FROM:TO:RATE`` -> (from km/h, to km/h, signed rate km/h per s).

    Raises:
        ParameterError: not three numbers, a rate that is not positive, FROM = TO.
    """
    parts = text.split(":")
    if len(parts) != 3:
        raise ParameterError(f"--ramp {text!r}: expected FROM:TO:RATE (km/h, km/h, km/h per s)")
    lo, hi, rate = (to_float("--ramp", s) for s in parts)
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"--ramp {text!r}: the rate must be positive (km/h per second), "
                             f"got {rate:g}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ParameterError(f"--ramp {text!r}: speeds must be finite")
    if lo == hi:
        raise ParameterError(f"--ramp {text!r}: FROM and TO are equal (use --speed)")
    return lo, hi, math.copysign(rate, hi - lo)


def parse_disturb(items: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for text in items:
        name, sep, value = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--disturb {text!r}: expected NAME=VALUE")
        if name in out:
            raise ParameterError(f"--disturb {name} is given twice; give each coordinate "
                                 "once")
        out[name] = to_float(f"--disturb {name}", value)
    return out


def _positive(flag: str, text: str) -> float:
    value = to_float(flag, text)
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"{flag} must be a positive number, got {text}")
    return value


def csv_text(sim: timedomain.Simulation) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s", "speed_kmh", *sim.k.state_names])
    for t, v, row in zip(sim.t, sim.speed_kmh, sim.x):
        w.writerow([repr(float(t)), repr(float(v)), *map(repr, map(float, row))])
    return buf.getvalue()


def record(sim: timedomain.Simulation, wall_s: float, files: list[str]) -> dict:
    """The JSON sidecar: model, parameters, hashes, the run's set-up, solver statistics
    and how it ended."""
    k = sim.k
    man = kernels.manifest()
    entry = man["modules"].get(k.name, {})
    crossings = sim.flange_crossings()
    contacts = [c for c in crossings if c["enters"]]
    at_start = sim.beyond_at_start()
    # the first flange contact: at t = 0 where a wheelset starts at or beyond the
    # clearance (its first crossing is then where it leaves), else the first crossing
    if at_start:
        top = max(at_start, key=lambda b: abs(b["y_m"]))
        first = {"t": 0.0, "state": top["state"], "side": top["side"], "at_start": True}
    else:
        first = ({"t": contacts[0]["t"], "state": contacts[0]["state"],
                  "side": contacts[0]["side"], "at_start": False} if contacts else None)
    return {
        "model": {"dof": k.dof, "creep": k.creep, "equations": k.equations,
                  "contact": k.contact, "module": k.name},
        "kernel_hashes": {"source_hash": man.get("source_hash"),
                          "module_sha256": entry.get("sha256")},
        "parameters": sim.params.as_dict(),
        "assumed": sim.params.assumed(),
        "start": {"speed_kmh": sim.start_kmh, "rate_kmh_per_s": sim.rate_kmh_s,
                  "duration_s": sim.duration,
                  "equilibrium": None if sim.start is None
                  else dict(zip(k.state_names, map(float, sim.start.x))),
                  "equilibrium_flags": None if sim.start is None else list(sim.start.flags),
                  "disturbance": sim.disturbance,
                  "initial_state": dict(zip(k.state_names, map(float, sim.x0)))},
        "solver": {"method": integrate.METHOD, "rtol": sim.rtol, "atol": sim.atol,
                   **sim.run.stats, "wall_s": wall_s},
        "ending": sim.ending(),
        "flange_clearance_m": sim.delta,
        "max_abs_lateral_m": sim.max_abs_lateral(),
        "beyond_flange_clearance_at_start": at_start,
        "first_flange_contact": first,
        "flange_contacts": len(contacts),
        "flange_clearance_crossings": len(crossings),
        "samples": len(sim.t),
        "columns": ["time_s", "speed_kmh", *k.state_names],
        "die_out": die_out(sim),
        "files": files,
    }


def die_out(sim: timedomain.Simulation) -> dict | None:
    """On a ramp that lowers the speed from hunting (the first window's amplitude at
    least the threshold): where the leading wheelset's oscillation died out, by the
    definition of :mod:`railhunt.nonlinear.ramp` (None on other runs)."""
    if sim.rate_kmh_s >= 0 or not len(sim.t):
        return None
    lead = int(sim.lateral[0])
    threshold = ramp.DEFAULT_FRACTION * sim.delta
    centres, amps = ramp.window_amplitudes(sim.t, sim.x[:, lead], ramp.DEFAULT_WINDOW)
    if not amps.size or amps[0] < threshold:
        return None
    t = ramp.crossing_below(centres, amps, threshold)
    return {"state": sim.k.state_names[lead], "threshold_m": threshold,
            "window_s": ramp.DEFAULT_WINDOW,
            "speed_kmh": None if t is None else sim.start_kmh + sim.rate_kmh_s * t,
            "t": t}


def plot(path: Path, sim: timedomain.Simulation) -> None:
    from railhunt.report import plotting
    ramp = sim.rate_kmh_s != 0.0
    fig, axes = plotting.subplots(2 if ramp else 1, 1, figsize=(8, 7 if ramp else 4.2),
                                  squeeze=False)
    names = [sim.k.state_names[i] for i in sim.lateral]
    for ax, xs, label in ((axes[0, 0], sim.t, "time (s)"),
                          *(((axes[1, 0], sim.speed_kmh, "speed (km/h)"),) if ramp else ())):
        for j, i in enumerate(sim.lateral):
            ax.plot(xs, sim.x[:, i] * 1e3, lw=0.8, label=names[j])
        edge, what = vehicle.lateral_edge(sim.params, sim.k.contact)
        for s in (1, -1):
            ax.axhline(s * edge * 1e3, color="k", ls="--", lw=0.8,
                       label=f"{what} ±{edge * 1e3:.3g} mm" if s > 0 else None)
        ax.set_xlabel(label)
        ax.set_ylabel("lateral displacement (mm)")
        if ramp and xs is sim.speed_kmh and sim.rate_kmh_s < 0:
            ax.invert_xaxis()  # read in the ramp's direction
    end = sim.ending()
    k = sim.k
    title = (f"{k.dof}-DOF {k.creep} creep{sim.params.friction_text()}, {k.contact} contact, "
             + (f"{sim.start_kmh:g} km/h" if not ramp else
                f"ramp from {sim.start_kmh:g} km/h at {sim.rate_kmh_s:g} km/h/s"))
    if end["status"] != "finished":
        title += f"\n{end['status']} at t = {end['t']:.4g} s"
    axes[0, 0].set_title(title, fontsize=9)
    plotting.legend_below(axes[-1, 0], ncol=3)
    fig.tight_layout()
    plotting.save(fig, path)


def summary(sim: timedomain.Simulation, doc: dict) -> str:
    k = sim.k
    end = doc["ending"]
    speed = (f"{sim.start_kmh:g} km/h" if sim.rate_kmh_s == 0 else
             f"{sim.start_kmh:g} km/h at {sim.rate_kmh_s:+g} km/h/s")
    lines = [f"{k.dof}-DOF, {k.creep} creep{sim.params.friction_text()}, "
             f"{doc['model']['contact']} contact, {speed}, "
             f"{sim.duration:g} s: {end['status']}"
             + ("" if end["status"] == "finished" else
                f" at t = {end['t']:.6g} s ({end['speed_kmh']:.4g} km/h): {end['reason']}")]
    s = doc["solver"]
    lines.append(f"  {s['steps']} steps ({s['rejected']} rejected, "
                 f"{s['stability_limited_steps']} limited by stability), {s['evaluations']} "
                 f"evaluations, {s['wall_s'] * 1e3:.1f} ms")
    lat = doc["max_abs_lateral_m"]
    top = max(lat, key=lat.get)
    edge = ("the profiles' flanges; the paper's clearance delta" if k.contact == "profile"
            else "flange clearance")
    lines.append(f"  largest |lateral displacement|: {top} {lat[top] * 1e3:.4g} mm ({edge} "
                 f"{sim.delta * 1e3:.4g} mm)")
    if sim.params.profile is not None and k.contact == "profile":
        lines.append("  " + sim.params.contact_line())
        reach = sim.params.profile.range_mm
        if lat[top] * 1e3 > reach:
            lines.append(f"  beyond the contact table's +-{reach:g} mm (the wheel climbs its "
                         "flange there): outside the model, the functions continue along "
                         "their tangents")
    first = doc["first_flange_contact"]
    outside = " (outside the tread-contact model)" if doc["model"]["contact"] == "tread" else ""
    n = doc["flange_contacts"]
    if first and first["at_start"]:
        crossings = sim.flange_crossings()
        beyond = ", ".join(f"{b['state']} {b['y_m'] * 1e3:.4g} mm"
                           for b in doc["beyond_flange_clearance_at_start"])
        lines.append(f"  at or beyond the flange clearance from the start (t = 0): {beyond}"
                     + outside + "; "
                     + (f"then crossed {_times(len(crossings))}, first by "
                        f"{crossings[0]['state']} at t = {crossings[0]['t']:.6g} s"
                        + (f" ({_times(n, 'more flange contact')})" if n else "")
                        if crossings else "not crossed after"))
    elif first:
        lines.append(f"  {_times(n, 'flange contact')}, first by {first['state']} at "
                     f"t = {first['t']:.6g} s" + outside)
    d = doc["die_out"]
    if d is not None:
        lines.append(f"  the amplitude of {d['state']} (over {d['window_s']:g} s windows) "
                     + (f"fell below {d['threshold_m'] * 1e3:.3g} mm at {d['speed_kmh']:.4g} "
                        f"km/h, t = {d['t']:.4g} s" if d["t"] is not None else
                        f"stayed above {d['threshold_m'] * 1e3:.3g} mm to the end"))
    return "\n".join(lines)


def _times(n: int, what: str | None = None) -> str:
    """``1 time``, ``3 times``; with ``what``: ``1 flange contact``, ``2 flange contacts``."""
    if what is None:
        return f"{n} {'time' if n == 1 else 'times'}"
    return f"{n} {what}{'' if n == 1 else 's'}"


def _run(args) -> int:
    params = cli.parameters(args)
    lo, hi = cli.speed_range(args.speed_range)
    if args.ramp is not None:
        start, stop, rate = parse_ramp(args.ramp)
        ramp_time = (stop - start) / rate
        duration = ramp_time if args.duration is None else _positive("--duration", args.duration)
        if duration > ramp_time * (1 + 1e-12):
            raise ParameterError(f"--duration {args.duration} s is longer than the ramp "
                                 f"({ramp_time:g} s from {start:g} to {stop:g} km/h)")
        speeds = (start, start + rate * duration)
    else:
        start, rate = to_float("--speed", args.speed), 0.0
        if args.duration is None:
            raise ParameterError("--duration is required with --speed")
        duration = _positive("--duration", args.duration)
        speeds = (start, start)
    for v in speeds:
        if not MIN_SPEED_KMH <= v <= MAX_SPEED_KMH:
            raise ParameterError(f"speed {v:g} km/h: {speed_bound(v)}")
        if not (lo <= v <= hi):
            raise ParameterError(f"speed {v:g} km/h is outside the speed range {lo:g}:{hi:g} "
                                 "(--speed-range)")
    dt = _positive("--dt", args.dt)
    timedomain.check_rows(args.dof, duration, dt)
    rtol = _positive("--rtol", args.rtol)
    if rtol >= 1:
        raise ParameterError(f"--rtol must be below 1, got {args.rtol}")
    atol = _positive("--atol", args.atol)
    disturb = parse_disturb(args.disturb)
    k = kernels.load(args.dof, args.creep, args.equations, args.contact)
    timedomain.disturbance_vector(k, disturb)  # names checked before anything is written
    x0, checked = (None, None) if args.start_file is None else read_state(
        Path(args.start_file), k)
    out = cli.output_folder(args.out)
    paths = [out / CSV_NAME, out / JSON_NAME] + ([out / PLOT_NAME] if args.plot else [])
    for path in paths:
        if path.exists() and not path.is_file():
            raise ParameterError(f"{path} exists and is not a file")
    with cli.owned_folder(out, "simulate"):
        t0 = time.perf_counter()
        sim = timedomain.simulate(k, params, start, duration, disturb, rate, dt, rtol,
                                  atol, x0=x0, from_kmh=lo)
        wall = time.perf_counter() - t0
        doc = record(sim, wall, [str(p) for p in paths])
        doc["start"]["from_file"] = None if args.start_file is None else str(args.start_file)
        doc["start"]["from_file_model_checked"] = checked
        text = cli.json_text(doc, indent=1)
        journal.publish(out, [(CSV_NAME, csv_text(sim)), (JSON_NAME, text + "\n")],
                        [(PLOT_NAME, lambda path: plot(path, sim))] if args.plot else [],
                        products=(PLOT_NAME,))
    if args.json:
        print(text)
    else:
        print(summary(sim, doc))
        print("wrote " + ", ".join(doc["files"]))
    return 0 if sim.finished else EXIT_BLEW_UP


def main(argv: list[str] | None = None) -> int:
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
