"""The command ``python -m railhunt.contact``: wheel-rail contact geometry and the EN
15302 equivalent conicity.

    python -m railhunt.contact [--wheel S1002|FILE] [--rail 60E1|FILE] [--gauge MM]
                               [--inclination 1:40] [--flange-back MM] [--radius MM]
                               [--set NAME=VALUE] [--params FILE]
                               [--out DIR] [--plot] [--json]
    python -m railhunt.contact --dr FILE [--spacing MM] [--radius MM]

The setup is the canonical parameters ``gauge``, ``gauge_depth``, ``rail_incl``,
``flange_back`` and ``r0`` (SI units, docs/parameters.md), given by ``--set`` and
``--params`` as in every command; ``--gauge``, ``--gauge-depth``, ``--inclination``,
``--flange-back`` and ``--radius`` are shortcuts for them in mm (and ``1:N``), and
giving one both ways is refused. The left and right options override one side.

From profiles it computes the contact geometry (:mod:`railhunt.wheelrail.geometry`)
and writes it to ``DIR/contact.csv``; from a ``dr`` file it takes that function. Either
way it prints the setup, ``tan(gamma_e)`` at 3 mm and the conicity table
(:mod:`railhunt.wheelrail.conicity`), and writes ``DIR/contact.json`` (and with
``--plot`` the sheet ``DIR/contact.png``), all at once while owning the folder
(:func:`railhunt.studies.running.owned_folder`; the table and the sheet of an earlier
run are removed where this one has none). Bad input is one ``error:`` line and exit
code 2, with nothing written.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from railhunt import cli
from railhunt.model.params import (
    SETUP,
    ParameterError,
    Parameters,
    UnusedParameterWarning,
    read_overrides,
    table,
    to_float,
)
from railhunt.studies import journal
from railhunt.wheelrail import conicity as con
from railhunt.wheelrail import geometry, profiles, track

CSV_NAME, JSON_NAME, PLOT_NAME = "contact.csv", "contact.json", "contact.png"
DEFAULT_OUT = Path("results") / "contact"
#: the contact-point distance for a dr file when none is given: EN 15302's reference
DEFAULT_SPACING_MM = 1500.0
#: displacements whose contact points the sheet draws, mm
SHEET_DISPLACEMENTS = (-8.0, -4.0, 0.0, 4.0, 8.0)

_PROFILE_FLAGS = ("wheel", "wheel_left", "wheel_right", "rail", "rail_left", "rail_right",
                  "gauge", "gauge_depth", "inclination", "inclination_left",
                  "inclination_right", "flange_back", "radius_left", "radius_right",
                  "range", "step", "no_roll")


#: the options that are shortcuts for parameters: option's dest -> (parameter, flag)
SHORTCUTS = {"gauge": ("gauge", "--gauge"), "gauge_depth": ("gauge_depth", "--gauge-depth"),
             "inclination": ("rail_incl", "--inclination"),
             "flange_back": ("flange_back", "--flange-back"), "radius": ("r0", "--radius")}
#: the parameters this command uses: the wheel-rail setup and the nominal wheel radius
USED = (*SETUP, "r0")


def _parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(
        prog="python -m railhunt.contact",
        description="Contact geometry of a wheelset on its rails and the EN 15302 equivalent "
                    f"conicity: DIR/{CSV_NAME} (the geometry table), DIR/{JSON_NAME} and, with "
                    f"--plot, DIR/{PLOT_NAME}. Lengths in mm.")
    g = ap.add_argument_group("profiles (built-in names or two-column files, see docs/contact.md)")
    g.add_argument("--wheel", default="S1002", metavar="NAME|FILE",
                   help="both wheels: S1002 (default), cone:LAM or a file")
    g.add_argument("--wheel-left", metavar="NAME|FILE", help="the left wheel (default --wheel)")
    g.add_argument("--wheel-right", metavar="NAME|FILE", help="the right wheel (default --wheel)")
    g.add_argument("--rail", default="60E1", metavar="NAME|FILE",
                   help="both rails: 60E1 (default; UIC60), circle:R or a file")
    g.add_argument("--rail-left", metavar="NAME|FILE", help="the left rail (default --rail)")
    g.add_argument("--rail-right", metavar="NAME|FILE", help="the right rail (default --rail)")
    t = ap.add_argument_group(
        "track and wheelset (shortcuts, in mm, for the parameters gauge, gauge_depth, "
        "rail_incl, flange_back and r0 in SI units: --set or --params give them as well)")
    t.add_argument("--gauge", metavar="MM",
                   help=f"track gauge, the parameter gauge (default {track.DEFAULT_GAUGE_MM:g})")
    t.add_argument("--gauge-depth", metavar="MM",
                   help="depth below the top of the rail at which the gauge is measured, the "
                        f"parameter gauge_depth (default {track.DEFAULT_GAUGE_DEPTH_MM:g})")
    t.add_argument("--inclination", metavar="1:N|0",
                   help="both rails' inclination, the parameter rail_incl: 1:40 (default), "
                        "1:20, 0 (a rail file already in track coordinates)")
    t.add_argument("--inclination-left", metavar="1:N|0", help="the left rail's (default "
                   "--inclination)")
    t.add_argument("--inclination-right", metavar="1:N|0", help="the right rail's (default "
                   "--inclination)")
    t.add_argument("--flange-back", metavar="MM",
                   help=f"distance between the flange backs, the parameter flange_back (default "
                        f"{track.DEFAULT_FLANGE_BACK_MM:g})")
    t.add_argument("--radius", metavar="MM",
                   help="both wheels' radius at the tape circle, the parameter r0 (default "
                        "430); with --dr the nominal rolling radius")
    t.add_argument("--radius-left", metavar="MM", help="the left wheel's (default --radius)")
    t.add_argument("--radius-right", metavar="MM", help="the right wheel's (default --radius)")
    t.add_argument("--params", type=Path, metavar="FILE",
                   help="TOML file of parameters by canonical name (docs/parameters.md); this "
                        "command uses " + ", ".join(USED))
    t.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="one parameter in SI units (repeatable, each name once), e.g. "
                        "--set gauge=1.437 --set rail_incl=0.05")
    m = ap.add_argument_group("geometry table")
    m.add_argument("--range", default=str(geometry.DEFAULT_HALF_RANGE_MM), metavar="MM",
                   help=f"lateral displacements from -MM to MM (default "
                        f"{geometry.DEFAULT_HALF_RANGE_MM:g})")
    m.add_argument("--step", default=str(geometry.DEFAULT_STEP_MM), metavar="MM",
                   help=f"displacement step (default {geometry.DEFAULT_STEP_MM:g})")
    m.add_argument("--no-roll", action="store_true",
                   help="keep the wheelset level instead of rolling it until both wheels "
                        "touch (how the EN 15302 reference results are computed)")
    c = ap.add_argument_group("conicity of a given function")
    c.add_argument("--dr", metavar="FILE",
                   help="a rolling-radius difference function, two columns y and "
                        "dr = r_left - r_right (mm), instead of profiles")
    c.add_argument("--spacing", metavar="MM",
                   help=f"with --dr: the contact points' lateral distance (default "
                        f"{DEFAULT_SPACING_MM:g})")
    ap.add_argument("--amplitudes", metavar="LO:HI[:STEP]",
                    help="amplitudes of the conicity table (default 1:10:0.1; amplitudes the "
                         "function cannot hold are left out of the default table, and refused "
                         "when given here)")
    cli.add_output_arg(ap, DEFAULT_OUT)
    ap.add_argument("--plot", action="store_true",
                    help=f"write DIR/{PLOT_NAME}: the profiles with contact points, dr, the "
                         "contact angles and tan(gamma_e) against amplitude")
    ap.add_argument("--json", action="store_true", help=f"print DIR/{JSON_NAME} on stdout")
    return ap


def _mm(flag: str, text: str, positive: bool = True) -> float:
    v = to_float(flag, text)
    if not math.isfinite(v) or (positive and v <= 0):
        raise ParameterError(f"{flag} must be a positive number of mm, got {text}")
    return v


def _inclination(flag: str, text: str) -> float:
    try:
        return track.parse_inclination(text)
    except profiles.ProfileError as exc:
        raise ParameterError(f"{flag}: {exc}") from None


def _side_profile(args, kind: str, side: str) -> profiles.Profile:
    """The ``kind`` profile of one side: ``--wheel-left`` where given (an empty name
    too, which is refused), else ``--wheel``."""
    own = getattr(args, f"{kind}_{side}")
    if own is not None:
        return cli.read_profile(f"--{kind}-{side}", own, kind)
    return cli.read_profile(f"--{kind}", getattr(args, kind), kind)


def parse_amplitudes(text: str | None) -> tuple[np.ndarray, bool]:
    """``LO:HI[:STEP]`` (mm) -> the amplitudes and whether the user chose them."""
    if text is None:
        return np.array(con.DEFAULT_AMPLITUDES_MM), False
    parts = text.split(":")
    if len(parts) not in (2, 3):
        raise ParameterError(f"--amplitudes {text!r}: expected LO:HI or LO:HI:STEP in mm")
    lo, hi = (to_float("--amplitudes", p) for p in parts[:2])
    step = to_float("--amplitudes", parts[2]) if len(parts) == 3 else 0.1
    if not all(math.isfinite(v) for v in (lo, hi, step)) or lo <= 0 or hi < lo or step <= 0:
        raise ParameterError(f"--amplitudes {text!r}: need 0 < LO <= HI and STEP > 0 (mm)")
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if n > 10_000:
        raise ParameterError(f"--amplitudes {text!r}: {n} amplitudes; at most 10000")
    return np.round(lo + step * np.arange(n), 10), True


def _in_mm(metres: float) -> float:
    """A length in metres as mm, without the last-digit noise of the product (1.437 m is
    1437 mm, as ``--gauge 1437`` gives)."""
    return float(f"{1000.0 * metres:.12g}")


def parameters(args) -> tuple[Parameters, set[str]]:
    """The parameters of ``--params``, ``--set`` and the shortcut options, checked as a
    whole, and the names ``--params`` and ``--set`` gave.

    A parameter given both by its shortcut and by ``--set`` or ``--params`` is refused;
    one this command does not use (a vehicle parameter) is warned about.

    Raises:
        ParameterError: naming the option or the parameter.
    """
    given = read_overrides(args.params, args.set)
    values = dict(given)
    for dest, (name, flag) in SHORTCUTS.items():
        text = getattr(args, dest)
        if text is None:
            continue
        if name in given:
            raise ParameterError(
                f"{flag} {text} and the parameter {name} = {given[name]:g} (--set or --params) "
                f"both give the {table()[name].meaning.split(',')[0]}: give one")
        values[name] = (_inclination(flag, text) if name == "rail_incl"
                        else float(f"{_mm(flag, text) / 1000.0:.12g}"))
    unused = [n for n in given if n not in USED]
    if unused:
        warnings.warn(UnusedParameterWarning(
            f"{', '.join(unused)}: python -m railhunt.contact uses only {', '.join(USED)}; "
            f"{'this is a parameter' if len(unused) == 1 else 'these are parameters'} of the "
            "vehicle"), stacklevel=2)
    return Parameters(values), set(given)


def build_setup(args, params: Parameters) -> track.Setup:
    """The setup the options and parameters describe (profiles read and checked here).

    Raises:
        ParameterError: naming the option and the value or file.
    """
    p = params.values
    radius = _in_mm(p["r0"])
    incl = p["rail_incl"]
    w, r = ({side: _side_profile(args, kind, side) for side in ("left", "right")}
            for kind in ("wheel", "rail"))
    values = {
        "gauge": _in_mm(p["gauge"]), "gauge_depth": _in_mm(p["gauge_depth"]),
        "flange_back": _in_mm(p["flange_back"]),
        "inclination_left": (_inclination("--inclination-left", args.inclination_left)
                             if args.inclination_left is not None else incl),
        "inclination_right": (_inclination("--inclination-right", args.inclination_right)
                              if args.inclination_right is not None else incl),
        "radius_left": (_mm("--radius-left", args.radius_left)
                        if args.radius_left is not None else radius),
        "radius_right": (_mm("--radius-right", args.radius_right)
                         if args.radius_right is not None else radius),
    }
    try:
        return track.Setup(w["left"], w["right"], r["left"], r["right"], **values)
    except profiles.ProfileError as exc:
        raise ParameterError(str(exc)) from None


def geometry_csv(table: geometry.ContactTable) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table.column_names())
    for row in table.rows():
        w.writerow([f"{v:.10g}" for v in row])
    return buf.getvalue()


def setup_lines(setup: track.Setup, table: geometry.ContactTable) -> list[str]:
    s = setup
    same = lambda a, b: a if a == b else f"{a} (left), {b} (right)"  # noqa: E731
    lines = [f"wheels: {same(s.wheel_left.name, s.wheel_right.name)}, radius "
             f"{same(f'{s.radius_left:g}', f'{s.radius_right:g}')} mm at the tape circle",
             f"rails: {same(s.rail_left.name, s.rail_right.name)}, inclination "
             f"{same(track.inclination_text(s.inclination_left), track.inclination_text(s.inclination_right))}",
             f"gauge {s.gauge:g} mm ({s.gauge_depth:g} mm below the top of the rail), "
             f"flange-back spacing {s.flange_back:g} mm",
             f"contact geometry: y from {table.y[0]:g} to {table.y[-1]:g} mm every "
             f"{table.y[1] - table.y[0]:g} mm, "
             + ("wheelset rolled until both wheels touch" if table.roll_included
                else "wheelset kept level (no roll)")
             + f"; contact points {table.contact_distance(0.0):.2f} mm apart when centred"]
    lines.append(f"contact-point jumps: {len(table.jumps) or 'none'}")
    for j in table.jumps:
        lines.append(f"  {j.side} wheel at y = {j.y:+.4f} mm: from {j.wheel_before:.2f} to "
                     f"{j.wheel_after:.2f} mm on the wheel, dr {j.dr_before:.3f} -> "
                     f"{j.dr_after:.3f} mm")
    return lines


def conicity_lines(c: con.Conicity) -> list[str]:
    lines = [f"{'amplitude_mm':>12} {'tan_gamma_e':>11} {'harmonic':>9} {'wavelength_m':>12}"]
    for a, t, h, w in zip(c.amplitude, c.tan_gamma_e, c.tan_gamma_harmonic, c.wavelength):
        lines.append(f"{a:>12.1f} {t:>11.4f} {h:>9.4f} {w:>12.3f}")
    return lines


def plot(path: Path, c: con.Conicity, table: geometry.ContactTable | None,
         dr_xy: tuple[np.ndarray, np.ndarray] | None, title: str) -> None:
    """The field's sheet: the left wheel and rail with the contact points at
    :data:`SHEET_DISPLACEMENTS`, ``dr(y)``, the contact angles and ``tan(gamma_e)``
    against amplitude (only the last two panels' data exist for a ``dr`` file)."""
    from railhunt.report import plotting
    fig, axes = plotting.subplots(2, 2, figsize=(11, 9.5))
    ax_p, ax_dr, ax_d, ax_c = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    if table is not None:
        s = table.setup
        rail = track.place_rail(s.rail_left, s.inclination_left, s.gauge, s.gauge_depth, "left")
        ax_p.plot(rail.eta, rail.z, color="k", lw=1.2, label=f"left rail {s.rail_left.name}")
        centred = table.at(0.0)
        # the wheel where it stands with the wheelset centred (roll neglected in the
        # drawing: it is below a milliradian there)
        ax_p.plot(s.tape_circle + s.wheel_left.y,
                  centred["z_axle"] - s.radius_left + s.wheel_left.z, color="0.5", lw=1.0,
                  label=f"left wheel {s.wheel_left.name}, wheelset centred")
        for i, yv in enumerate(v for v in SHEET_DISPLACEMENTS
                               if table.y[0] <= v <= table.y[-1]):
            row = table.at(yv)
            ax_p.plot(row["eta_left"], float(rail.curve(row["eta_left"])),
                      ls="none", **{**plotting.style(i), "ms": 6},
                      label=f"y = {yv:+g} mm: wheel {row['wheel_left']:.1f}, "
                            f"{np.degrees(row['delta_left']):.3g} deg")
        ax_p.set_xlabel("distance from the track centre (mm)")
        ax_p.set_ylabel("height (mm)")
        ax_p.set_ylim(-32, 6)
        ax_p.set_title("left wheel and rail, contact points at displacements y", fontsize=9)
        plotting.legend_below(ax_p, ncol=2)
        ax_d.plot(table.y, np.degrees(table.delta_left), label="left wheel")
        ax_d.plot(table.y, np.degrees(table.delta_right), ls="--", label="right wheel")
        ax_d.set_xlabel("lateral displacement y (mm)")
        ax_d.set_ylabel("contact angle (deg)")
        ax_d.set_title("contact angles", fontsize=9)
        plotting.legend_below(ax_d)
        y, dr = table.y, table.dr
    else:
        y, dr = dr_xy
        for ax in (ax_p, ax_d):
            ax.axis("off")
        ax_p.text(0.5, 0.5, "dr from a file:\nno profiles", ha="center", va="center")
    ax_dr.plot(y, dr, lw=1.0, label="dr = r_left - r_right")
    if table is not None:
        for j in table.jumps:
            ax_dr.axvline(j.y, color="0.7", lw=0.6)
    ax_dr.set_xlabel("lateral displacement y (mm)")
    ax_dr.set_ylabel("rolling-radius difference (mm)")
    ax_dr.set_title("dr(y)" + (" (grey: contact-point jumps)" if table is not None and table.jumps
                               else ""), fontsize=9)
    ax_c.plot(c.amplitude, c.tan_gamma_e, label="EN 15302 Annex B")
    ax_c.plot(c.amplitude, c.tan_gamma_harmonic, ls="--", label="harmonic linearisation")
    i3 = np.flatnonzero(np.isclose(c.amplitude, con.QUOTED_AMPLITUDE_MM))
    if i3.size:
        ax_c.plot([3.0], [c.tan_gamma_e[i3[0]]], "ko", ms=5,
                  label=f"tan(gamma_e) at 3 mm = {c.tan_gamma_e[i3[0]]:.4f}")
    ax_c.set_xlabel("amplitude (mm)")
    ax_c.set_ylabel("equivalent conicity tan(gamma_e)")
    ax_c.set_title("equivalent conicity", fontsize=9)
    plotting.legend_below(ax_c)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    plotting.save(fig, path)


def _check_out(out: Path, plot_wanted: bool) -> list[Path]:
    if out.exists() and not out.is_dir():
        raise ParameterError(f"output folder {out} is a file, not a folder")
    paths = [out / CSV_NAME, out / JSON_NAME] + ([out / PLOT_NAME] if plot_wanted else [])
    for path in paths:
        if path.exists() and not path.is_file():
            raise ParameterError(f"{path} exists and is not a file")
    return paths


def _run(args) -> int:
    out = cli.output_folder(args.out)
    amps, chosen = parse_amplitudes(args.amplitudes)
    t0 = time.perf_counter()
    params, named = parameters(args)
    if args.dr is not None:
        defaults = _parser()
        given = [f"--{k.replace('_', '-')}" for k in _PROFILE_FLAGS
                 if getattr(args, k) != defaults.get_default(k)]
        given += [f"{n} (--set or --params)" for n in SETUP if n in named]
        if given:
            raise ParameterError(f"--dr takes the conicity of the given function; "
                                 f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} "
                                 "to profiles (drop them or --dr)")
        spacing = _mm("--spacing", args.spacing) if args.spacing else DEFAULT_SPACING_MM
        radius = _in_mm(params.values["r0"])
        paths = _check_out(out, args.plot)[1:]
        try:
            y, dr = con.read_dr(args.dr)
            c = con.equivalent_conicity(y, dr, spacing, radius, amps, label=f"--dr {args.dr}",
                                        strict=chosen)
        except con.ConicityError as exc:
            raise ParameterError(str(exc)) from None
        table, texts = None, []
        head = [f"rolling-radius difference from {args.dr} ({y.size} points, y from {y[0]:g} "
                f"to {y[-1]:g} mm)",
                f"contact-point distance {spacing:g} mm, nominal radius {radius:g} mm"]
        record = {"source": {"dr_file": str(args.dr), "points": int(y.size)},
                  "parameters": {"r0": params.values["r0"]},
                  "setup": {"contact_distance_mm": spacing, "radius_mm": radius}}
        title = f"dr from {Path(args.dr).name}"
    else:
        if args.spacing is not None:
            raise ParameterError("--spacing applies to --dr; with profiles the contact points' "
                                 "distance comes from the geometry")
        setup = build_setup(args, params)
        half, step = _mm("--range", args.range), _mm("--step", args.step)
        if not 1e-4 <= step <= geometry.DEFAULT_STEP_MM + 1e-12:
            raise ParameterError(f"--step {args.step}: from 0.0001 to 0.01 mm (the table must "
                                 "resolve the contact-point jumps)")
        if half > 40.0:
            raise ParameterError(f"--range {args.range}: at most 40 mm (the flange is climbed "
                                 "long before)")
        paths = _check_out(out, args.plot)
        try:
            table = geometry.contact_table(setup, half, step, roll=not args.no_roll)
            c = table.conicity(amps, strict=chosen)
        except profiles.ProfileError as exc:
            raise ParameterError(str(exc)) from None
        head = setup_lines(setup, table)
        texts = [(out / CSV_NAME, geometry_csv(table))]
        record = {"source": {"profiles": {k: getattr(setup, k).describe() for k in
                                          ("wheel_left", "wheel_right", "rail_left",
                                           "rail_right")}},
                  # the canonical parameters the setup is built from (SI units); the
                  # left and right options override one side in "setup"
                  "parameters": {n: params.values[n] for n in USED},
                  "setup": {**setup.values(),
                            "inclination_left_text": track.inclination_text(setup.inclination_left),
                            "inclination_right_text": track.inclination_text(setup.inclination_right),
                            "contact_distance_mm": table.contact_distance(0.0),
                            "radius_mm": 0.5 * (setup.radius_left + setup.radius_right)},
                  "geometry": {"file": str(out / CSV_NAME), "columns": table.column_names(),
                               "rows": int(table.y.size), "range_mm": half, "step_mm": step,
                               "roll": table.roll_included, "sha256": table.key,
                               "jumps": [j.as_dict() for j in table.jumps]}}
        title = (f"{setup.wheel_left.name} on {setup.rail_left.name}, "
                 f"{track.inclination_text(setup.inclination_left)}, gauge {setup.gauge:g} mm")
    i3 = np.flatnonzero(np.isclose(c.amplitude, con.QUOTED_AMPLITUDE_MM))
    if not i3.size:
        raise ParameterError(f"tan(gamma_e) at {con.QUOTED_AMPLITUDE_MM:g} mm cannot be computed: "
                             f"the function holds amplitudes up to {c.amplitude.max(initial=0):g} "
                             "mm only" if c.amplitude.size else
                             "the function holds no amplitude of the table")
    t3 = float(c.tan_gamma_e[i3[0]])
    dropped = [float(a) for a in amps if not np.any(np.isclose(c.amplitude, a))]
    wall = time.perf_counter() - t0
    record.update({
        "tan_gamma_e_3mm": t3,
        "conicity": c.rows(),
        "conicity_method": {"standard": "EN 15302 Annex B: the nonlinear kinematic equation "
                                        "of the wheelset integrated over dr(y)",
                            "second_reading": "harmonic linearisation of dr (tan_gamma_harmonic)",
                            "contact_distance_mm": c.e, "radius_mm": c.r0, "y0_mm": c.y0},
        "amplitudes_not_held_mm": dropped,
        "wall_s": wall,
        "files": [str(p) for p in paths],
    })
    text = cli.json_text(record, indent=1)
    files = [(path.name, body) for path, body in texts] + [(JSON_NAME, text + "\n")]
    sheet = [(PLOT_NAME, lambda path: plot(path, c, table, None if table is not None
                                           else (y, dr), title))] if args.plot else []
    with cli.owned_folder(out, "contact"):
        # the geometry table and the sheet of an earlier run go where this one has none
        journal.publish(out, files, sheet, products=(CSV_NAME, PLOT_NAME))
    if args.json:
        print(text)
        return 0
    print("\n".join(head))
    print(f"tan(gamma_e) at 3 mm: {t3:.4f} (EN 15302 Annex B; harmonic linearisation "
          f"{float(c.tan_gamma_harmonic[i3[0]]):.4f})")
    if dropped:
        print(f"note: amplitudes above {c.amplitude.max():g} mm need dr beyond its range and "
              "are left out", file=sys.stderr)
    print("\n".join(conicity_lines(c)))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli.run(_run, _parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
