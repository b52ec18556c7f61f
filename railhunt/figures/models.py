"""The report's page beyond the paper: what railhunt's model options give for the
paper's vehicle (``--only models``).

For the 6, 14 and 20-DOF models on the Appendix curve, the eigenvalue critical speed
(:func:`railhunt.linear.search.critical_speed`), the frequency of its rightmost mode and
the criticality (with ``l1``) of the Hopf point there, for each setup of
:data:`SETUPS`: the paper's heuristic creep with tread contact; Polach's creep law with
constant friction 0.2, on Polach's dry rail and on his wet rail (``friction=``); and the
heuristic creep law on S1002 wheels and 60E1 rails (``contact="profile"``) at 1:40 and
1:20 with a gauge of 1435 mm and at 1:40 with 1437 mm, each with the equivalent conicity
at 3 mm of its contact geometry. And the critical speed against the friction
coefficient ``mu`` (Polach's ``mu0``) for Polach's law with constant friction beside the
heuristic law, on the 6 and 20-DOF models.

Files: ``models.csv`` (every point: the table's and the sweep's, one row each),
``models.json`` (the same rows, with each profile setup's contact description) and
``models.png`` (Vcr against ``mu``). ``--quick`` uses fewer values of ``mu``.
The page takes its own contact models whatever ``--contact`` says; ``--equations`` is
used as given.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from railhunt.figures.cases import MODELS as NAME
from railhunt.linear.analysis import EquilibriumError
from railhunt.linear.hopf import SPEED_DIGITS
from railhunt.linear.search import SPEED_RANGE, critical_speed
from railhunt.model.params import Parameters
from railhunt.report import plotting as pl
from railhunt.report import vcrplot as vp
from railhunt.studies import journal, running, warmup, workers
from railhunt.wheelrail.vehicle import ProfileContact

TITLE = "Beyond the paper: creep laws, friction and wheel-rail profiles"
HEADING = "Beyond the paper: the model options"
DOFS = (6, 14, 20)
FIXED = "Appendix values, 6250 m curve (phise 0.0873 rad)"


@dataclass(frozen=True)
class Setup:
    """One column of the page: a creep law, a contact model and what they are given.

    Attributes:
        key: the setup's name in the CSV.
        label: how the report names it.
        creep, contact: the model's creep law and contact (``critical_speed``'s).
        overrides: parameters set on the Appendix values (SI: ``gauge`` in m).
        friction: Polach's rail preset (``"dry"``, ``"wet"``) or None.
        profile: on the profiles (:class:`railhunt.wheelrail.vehicle.ProfileContact`,
            S1002 on 60E1 by default).
    """

    key: str
    label: str
    creep: str
    contact: str
    overrides: tuple[tuple[str, float], ...] = ()
    friction: str | None = None
    profile: bool = False

    def parameters(self, extra: dict | None = None) -> Parameters:
        """The setup's parameters, with ``extra`` overrides on top (``{"mu": 0.3}``)."""
        return Parameters({**dict(self.overrides), **(extra or {})}, friction=self.friction,
                          profile=ProfileContact() if self.profile else None)


SETUPS: tuple[Setup, ...] = (
    Setup("heuristic", "heuristic creep (17)-(19), tread contact (the paper's model)",
          "nonlinear", "tread"),
    Setup("polach", "Polach's law, constant friction mu 0.2", "polach", "tread"),
    Setup("polach-dry", "Polach's law, dry rail", "polach", "tread", friction="dry"),
    Setup("polach-wet", "Polach's law, wet rail", "polach", "tread", friction="wet"),
    Setup("profile-1in40-1435", "S1002/60E1 at 1:40, gauge 1435 mm", "nonlinear", "profile",
          profile=True),
    Setup("profile-1in20-1435", "S1002/60E1 at 1:20, gauge 1435 mm", "nonlinear", "profile",
          (("rail_incl", 0.05),), profile=True),
    Setup("profile-1in40-1437", "S1002/60E1 at 1:40, gauge 1437 mm", "nonlinear", "profile",
          (("gauge", 1.437),), profile=True),
)
BY_KEY = {s.key: s for s in SETUPS}
#: the sweep in mu: these setups (mu replaces their friction coefficient) on these models
SWEEP_SETUPS = ("heuristic", "polach")
SWEEP_LABELS = {"heuristic": "heuristic creep (17)-(19)",
                "polach": "Polach's law, constant friction"}
SWEEP_DOFS = (6, 20)
#: (first, last, points) of mu, and with --quick
MU_GRID, MU_QUICK = (0.1, 0.6, 11), (0.1, 0.6, 6)
TABLE, SWEEP = "table", "mu sweep"

COLUMNS = ["part", "dof", "setup", "creep", "contact", "friction", "mu", "rail_incl",
           "gauge_mm", "tan_gamma_e_3mm", "status", "vcr_kmh", "frequency_hz", "kind",
           "mode_body", "criticality", "l1", "hopf_kmh", "flags_at_vcr", "first_flagged_kmh",
           "equilibrium_lost_kmh", "equilibrium_lost_cause", "message"]


def mu_values(quick: bool) -> np.ndarray:
    first, last, num = MU_QUICK if quick else MU_GRID
    return np.array([float(f"{v:.6g}") for v in np.linspace(first, last, num)])


def grid_text(quick: bool) -> str:
    mus = mu_values(quick)
    return (f"speed {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g} km/h; the plot: mu from "
            f"{mus[0]:g} to {mus[-1]:g} ({len(mus)} points, linear)")


# --- computing -------------------------------------------------------------------------

def _round(v: float | None, digits: int) -> float | None:
    return None if v is None else round(float(v), digits)


def solve(part: str, dof: int, key: str, mu: float | None, equations: str) -> dict:
    """One point: the critical speed search of setup ``key`` on the ``dof`` model (with
    ``mu`` in place of its friction coefficient unless None) as a row of the page."""
    s = BY_KEY[key]
    params = s.parameters(None if mu is None else {"mu": mu})
    row = {"part": part, "dof": dof, "setup": key, "creep": s.creep, "contact": s.contact,
           "friction": s.friction or "", "mu": params.values["mu"],
           "rail_incl": params.values["rail_incl"] if s.profile else None,
           "gauge_mm": round(1000.0 * params.values["gauge"], 6) if s.profile else None,
           "tan_gamma_e_3mm": None, "contact_setup": "", "profile": None}
    if s.profile:
        describe = params.contact_table().describe()
        row.update(tan_gamma_e_3mm=describe.get("tan_gamma_e_3mm"),
                   contact_setup=params.contact_line(), profile=describe)
    try:
        r = critical_speed(dof, s.creep, params, equations=equations, contact=s.contact)
    except EquilibriumError as exc:  # no equilibrium at the lowest speed: data too
        return {**row, "status": "failed", "vcr_kmh": None, "frequency_hz": None, "kind": None,
                "mode_body": None, "criticality": None, "l1": None, "hopf_kmh": None,
                "flags_at_vcr": [], "first_flagged_kmh": {}, "equilibrium_lost_kmh": None,
                "equilibrium_lost_cause": None, "message": str(exc)}
    onset = r.onset
    return {**row, "status": r.status, "vcr_kmh": _round(r.vcr_kmh, SPEED_DIGITS),
            "frequency_hz": _round(r.frequency_hz, 4), "kind": r.kind, "mode_body": r.mode_body,
            "criticality": None if onset is None else onset.criticality,
            "l1": None if onset is None else onset.as_dict()["l1"],
            "hopf_kmh": None if onset is None or not onset.refined
            else _round(onset.speed_kmh, SPEED_DIGITS),
            "flags_at_vcr": list(r.flags),
            "first_flagged_kmh": {k: round(v, 2) for k, v in r.first_flagged_kmh.items()},
            "equilibrium_lost_kmh": _round(r.equilibrium_lost_kmh, 2),
            "equilibrium_lost_cause": r.loss_cause, "message": ""}


def points(quick: bool, equations: str = "paper") -> list[tuple]:
    """The ``solve`` arguments of every point of the page: the table's, then the sweep's."""
    table = [(TABLE, d, s.key, None, equations) for s in SETUPS for d in DOFS]
    sweep = [(SWEEP, d, key, float(mu), equations) for d in SWEEP_DOFS for key in SWEEP_SETUPS
             for mu in mu_values(quick)]
    return table + sweep


def compute(quick: bool, jobs: int, equations: str = "paper") -> list[dict]:
    """Every point of the page (the order of :func:`points`), on ``jobs`` processes
    (:class:`railhunt.studies.workers.Local`: none outlives the call). A cold cache
    compiles each model's kernels first, in parallel (:mod:`railhunt.studies.warmup`)."""
    todo = points(quick, equations)
    models = [(d, BY_KEY[k].creep, eq, BY_KEY[k].contact) for _, d, k, _, eq in todo]
    warmup.prepare(warmup.search_tasks(models), jobs)
    # the slow ones (20-DOF, profiles) first, so that the processes finish together
    order = sorted(range(len(todo)), key=lambda i: (-todo[i][1], not BY_KEY[todo[i][2]].profile))
    found = workers.Local(max(1, min(jobs, len(todo)))).map(solve, [todo[i] for i in order])
    by_index = dict(zip(order, found))
    return [by_index[i] for i in range(len(todo))]


def table_rows(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["part"] == TABLE]


def sweep_rows(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["part"] == SWEEP]


def row_of(rows: list[dict], dof: int, key: str) -> dict:
    """The table's row of setup ``key`` on the ``dof`` model."""
    return next(r for r in table_rows(rows) if r["dof"] == dof and r["setup"] == key)


# --- files -----------------------------------------------------------------------------

def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, list):
        return "+".join(v)
    if isinstance(v, dict):
        return "; ".join(f"{k} {x:.2f}" for k, x in v.items())
    return repr(v) if isinstance(v, float) else str(v)


def write_tables(out: Path, rows: list[dict]) -> None:
    """``models.csv`` and ``models.json`` (the rows, and each setup), written atomically."""
    setups = [{"key": s.key, "label": s.label, "creep": s.creep, "contact": s.contact,
               "overrides": dict(s.overrides), "friction": s.friction, "profile": s.profile}
              for s in SETUPS]
    journal.atomic_write_all([
        (out / f"{NAME}.csv", journal.csv_text(
            COLUMNS, [{k: _csv_value(r[k]) for k in COLUMNS} for r in rows])),
        (out / f"{NAME}.json", running.json_text(
            {"setups": setups, "rows": table_rows(rows), "mu_sweep": sweep_rows(rows)},
            indent=1) + "\n")])


def _point(r: dict) -> vp.VcrPoint:
    """A sweep's row as the plot draws it (a failure by its first clause: the plot's key
    has room for no more; models.csv has the whole message)."""
    return vp.VcrPoint(r["mu"], r["vcr_kmh"], r["status"], r["mode_body"] == "car body",
                       bool(r["flags_at_vcr"]), r["equilibrium_lost_kmh"],
                       r["message"].split(":")[0])


def plot(path: Path, rows: list[dict], equations: str = "paper") -> list[str]:
    """``models.png``: Vcr against mu, a panel per model of :data:`SWEEP_DOFS`, each with
    the heuristic law (solid) and Polach's law with constant friction (dashed); return
    the points that could not be drawn (to be printed)."""
    sweep = sweep_rows(rows)
    figure, axes = pl.subplots(1, len(SWEEP_DOFS), figsize=(6.4 * len(SWEEP_DOFS), 5.8),
                               squeeze=False, layout="constrained")
    xs = sorted({r["mu"] for r in sweep})
    notes = vp.Notes(top=SPEED_RANGE[1], low=SPEED_RANGE[0], xname="mu")
    for ax, dof in zip(axes[0], SWEEP_DOFS):
        curves = [vp.VcrCurve(f"{dof}-DOF, {SWEEP_LABELS[key]}",
                              [_point(r) for r in sweep if r["dof"] == dof and r["setup"] == key],
                              dashed=key != "heuristic")
                  for key in SWEEP_SETUPS]
        vp.draw_panel(ax, curves, vp.XScale(xs, log=False), notes)
        ax.set_title(f"{dof}-DOF, tread contact", fontsize=10)
    # every panel over the whole sweep, whichever points it could draw
    lo = min(ax.get_xlim()[0] for ax in axes[0])
    hi = max(ax.get_xlim()[1] for ax in axes[0])
    for ax in axes[0]:
        ax.set_xlim(lo, hi)
    figure.suptitle(f"Critical speed against the friction coefficient mu (Polach's mu0): "
                    f"heuristic creep and Polach's law ({equations} equations; {FIXED})",
                    fontsize=9)
    vp.figure_key(figure, notes)
    pl.save(figure, path)
    return notes.not_drawn


def publish(out: Path, rows: list[dict], equations: str = "paper") -> list[str]:
    """The page's files into ``out``; the points the plot could not draw."""
    write_tables(out, rows)
    return plot(out / f"{NAME}.png", rows, equations)


# --- the report's page -----------------------------------------------------------------

def vcr_text(r: dict) -> str:
    """The critical speed of a row in words (without its Hopf point)."""
    status = r["status"]
    if status == "failed":
        return f"failed: {r['message']}"
    if status == "stable":
        return f"stable to {SPEED_RANGE[1]:g} km/h"
    if status == "no-equilibrium":
        return (f"no crossing: the equilibrium ends at {r['equilibrium_lost_kmh']:.2f} km/h"
                + (f" ({r['equilibrium_lost_cause']})" if r["equilibrium_lost_cause"] else ""))
    v = (f"&le;{r['vcr_kmh']:.2f} km/h (unstable at the lower end)"
         if status == "unstable-below-range" else f"{r['vcr_kmh']:.2f} km/h")
    what = "divergence" if r["kind"] == "divergence" else f"{r['frequency_hz']:.3f} Hz"
    text = f"{v}, {what}, {r['mode_body']}"
    return ("outside the model: " + text) if status == "outside-model" else text


def criticality_text(r: dict) -> str:
    if not r["criticality"]:
        return ""
    return r["criticality"] + ("" if r["l1"] is None else f" (l1 {r['l1']:.4g})")


def flag_notes(r: dict) -> str:
    """The validity flags raised at or below the critical speed (anywhere without one)."""
    top = r["vcr_kmh"] if r["vcr_kmh"] is not None else math.inf
    return "; ".join(f"{flag} from {v:.2f} km/h" for flag, v in r["first_flagged_kmh"].items()
                     if v <= top)


def cell(r: dict) -> str:
    """A row in a cell of the page's table."""
    return "; ".join(t for t in (vcr_text(r), criticality_text(r), flag_notes(r)) if t)


def _md(text: str) -> str:
    return text.replace("|", "\\|")


def _conicity(rows: list[dict], key: str) -> str:
    v = row_of(rows, DOFS[0], key)["tan_gamma_e_3mm"]
    return "-" if not BY_KEY[key].profile else ("none" if v is None else f"{v:.4f}")


def _short(r: dict) -> str:
    if r["vcr_kmh"] is None:
        return f"stable to {SPEED_RANGE[1]:g} km/h" if r["status"] == "stable" else r["status"]
    below = "<=" if r["status"] == "unstable-below-range" else ""
    return (f"{below}{r['vcr_kmh']:.2f} km/h"
            + (" car body" if r["mode_body"] == "car body" else "")
            + (f" {r['criticality']}" if r["criticality"] else ""))


def summary_lines(rows: list[dict]) -> list[str]:
    """One line per setup, for the command's output."""
    return [f"{s.key}: " + ", ".join(f"{d}-DOF {_short(row_of(rows, d, s.key))}" for d in DOFS)
            for s in SETUPS]


def _sweep_value(r: dict) -> str:
    if r["vcr_kmh"] is None:
        return "stable" if r["status"] == "stable" else r["status"]
    v = (f"&le;{r['vcr_kmh']:.2f}" if r["status"] == "unstable-below-range"
         else f"{r['vcr_kmh']:.2f}")
    return v + ("\\*" if r["mode_body"] == "car body" else "")


def markdown(rows: list[dict]) -> list[str]:
    """The page's body in report.md after its introduction: the table, the profile
    setups' geometry, the sweep's table and plot."""
    lines = ["| setup | creep | contact | tan(gamma_e) at 3 mm | "
             + " | ".join(f"{d}-DOF" for d in DOFS) + " |",
             "|---|---|---|---:|" + "---|" * len(DOFS)]
    for s in SETUPS:
        lines.append("| " + " | ".join(_md(c) for c in (
            s.label, s.creep if s.creep != "nonlinear" else "heuristic", s.contact,
            _conicity(rows, s.key), *(cell(row_of(rows, d, s.key)) for d in DOFS))) + " |")
    lines += [""]
    kept = ProfileContact().describe()["kept_from_the_paper"]
    lines += ["The profile setups run the heuristic creep law with `contact=\"profile\"` "
              "and `Parameters(overrides, profile=ProfileContact())` (the contact "
              "functions of the profiles in place of the conicity `lam`, docs/contact.md):",
              ""]
    for s in SETUPS:
        if s.profile:
            line = row_of(rows, DOFS[0], s.key)["contact_setup"].removeprefix("on ")
            lines.append(f"- {_md(line)}")
    lines += ["", f"Kept from the paper on the profiles: {kept}. The contact functions are "
              f"smoothed with a Gaussian of {ProfileContact().smoothing_mm:g} mm (the "
              "linear Vcr depends on it: docs/contact.md).", ""]
    sweep = sweep_rows(rows)
    mus = sorted({r["mu"] for r in sweep})
    heads = [(d, k) for d in SWEEP_DOFS for k in SWEEP_SETUPS]
    lines += ["Vcr (km/h) against mu, tread contact, Polach's law with constant friction "
              "beside the heuristic law, which takes `mu` too (`*`: the first instability "
              "is a car-body mode; `failed`: no equilibrium at the lowest speed, "
              f"[{NAME}.csv]({NAME}.csv) says why):", "",
              "| mu | " + " | ".join(f"{d}-DOF {'heuristic' if k == 'heuristic' else 'Polach'}"
                                     for d, k in heads) + " |",
              "|---:|" + "---:|" * len(heads)]
    for mu in mus:
        by = {(r["dof"], r["setup"]): r for r in sweep if r["mu"] == mu}
        lines.append(f"| {mu:g} | " + " | ".join(_sweep_value(by[h]) for h in heads) + " |")
    lines += ["", f"![{NAME}]({NAME}.png)", ""]
    return lines


def _brief(r: dict) -> dict:
    """A row without its contact description (that is in models.json)."""
    return {k: v for k, v in r.items() if k != "profile"}


def section(rows: list[dict], quick: bool, command: str, wall: float,
            page_wall: float) -> dict:
    """The page's part of the report's record (as :func:`railhunt.figures.report.section`
    for the figures), with its body in report.md."""
    intro = [f"Computed over: {grid_text(quick)}. Fixed: {FIXED}. Data: "
             f"[{NAME}.csv]({NAME}.csv) (every point), [{NAME}.json]({NAME}.json) (with the "
             f"profile setups' contact geometry). This page took {page_wall:.0f} s.", "",
             "What railhunt's options give for the paper's vehicle, beyond the paper: its "
             "creep law replaced by Polach's (docs/creep.md), with constant friction "
             "`mu = 0.2` as the paper's (`creep=\"polach\"`) and with Polach's parameters "
             "for dry and wet rail (`friction=\"dry\"`, `\"wet\"`, with their `mu` 0.55 and "
             "0.3); and its conical tread contact replaced by the contact geometry of "
             "S1002 wheels on 60E1 rails (`contact=\"profile\"`, docs/contact.md) at two "
             "rail inclinations and two gauges. Each cell is "
             "`railhunt.linear.search.critical_speed(dof, creep, params, contact=...)`: "
             "the eigenvalue Vcr, the frequency and body of the rightmost mode there, the "
             "criticality of the Hopf point there (subcritical: `l1 > 0`, unstable cycles "
             "below Vcr; supercritical: `l1 < 0`, small stable cycles above it) and the "
             "validity flags raised at or below Vcr (`flange`: a wheelset beyond the "
             "flange clearance, where tread contact does not hold, while on the profiles "
             "the flange is part of the model; `saturated`: creep saturated).", ""]
    return {"title": TITLE, "heading": HEADING, "grid": grid_text(quick), "fixed": FIXED,
            "command": command, "wall_s": round(wall, 1), "page_wall_s": round(page_wall, 1),
            "claims": [], "rows": [_brief(r) for r in table_rows(rows)],
            "mu_sweep": [_brief(r) for r in sweep_rows(rows)],
            "body": intro + markdown(rows)}


def run(quick: bool, jobs: int, equations: str, stage: Path) -> tuple[list[dict], float,
                                                                      list[str]]:
    """Compute the page and write its files into ``stage``: (rows, wall time in s, the
    points the plot could not draw)."""
    start = time.perf_counter()
    rows = compute(quick, jobs, equations)
    not_drawn = publish(stage, rows, equations)
    return rows, time.perf_counter() - start, not_drawn
