"""The report's page for the nonlinear critical speed (``--only nonlinear``).

For the 6, 14 and 20-DOF nonlinear-creep models on the Appendix curve, each with tread
and with flange contact: the bifurcation diagram of :func:`railhunt.nonlinear.diagram.compute`
and, from its :meth:`~railhunt.nonlinear.diagram.Diagram.as_dict`, the eigenvalue Vcr, the
criticality (and ``l1``) of the Hopf point there, the nonlinear critical speed (or
"not found" with the diagram's reason and how each branch stopped), the amplitude of
the stable cycle at the eigenvalue Vcr and the ramp's die-out speed where the diagram
holds one. Nothing is recomputed here: every value is the diagram's.

Files: ``nonlinear.csv`` and ``nonlinear.json`` (the table; the JSON also holds each
case's whole diagram record), ``nonlinear.png`` (the speeds of every case side by
side) and one ``nonlinear-<dof>dof-<contact>.png`` per case (:func:`railhunt.report.diagramplot.plot`).
``--quick`` uses a coarser collocation mesh and follows each branch for at most
:data:`QUICK_POINTS` points (the shooting of the 14 and 20-DOF flange branches takes
most of the page's time past their first folds; their nonlinear critical speed, at the
lowest fold, comes within the first 20 points).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from railhunt.figures.cases import NONLINEAR as NAME
from railhunt.linear.search import SPEED_RANGE
from railhunt.model.params import Parameters
from railhunt.nonlinear import diagram
from railhunt.nonlinear.collocation import DEGREE, INTERVALS, Mesh
from railhunt.report import diagramplot
from railhunt.report import plotting as pl
from railhunt.studies import journal, running, workers

TITLE = "The nonlinear critical speed, tread and flange contact"
DOFS = (6, 14, 20)
CONTACTS = ("tread", "flange")
CREEP = "nonlinear"
FIXED = "Appendix values, 6250 m curve (phise 0.0873 rad), nonlinear creep"
#: the collocation mesh (intervals, degree): the diagram's default, and for --quick
FULL_MESH, QUICK_MESH = (INTERVALS, DEGREE), (8, 3)
#: --quick: the most points of a branch (the 6-DOF flange branch ends by itself at 59;
#: the 14 and 20-DOF ones go on to 99 and 113 in 17 and 34 s, or 10 and 13 s to here,
#: past their first three folds; measured on the Appendix values)
QUICK_POINTS = 60
#: a Hopf point within this of the eigenvalue Vcr (km/h) is the one at Vcr
SAME_SPEED_KMH = 1e-3

COLUMNS = ["case", "dof", "creep", "contact", "R_m", "phise_rad", "eigenvalue_vcr_kmh",
           "criticality", "l1", "nonlinear_vcr_kmh", "nonlinear_vcr_at", "nonlinear_vcr_note",
           "amplitude_at_nonlinear_vcr_m", "amplitude_at_eigenvalue_vcr_m",
           "ramp_die_out_kmh", "ramp_status", "hopf_points", "folds", "branch_stops",
           "lowest_stop_kmh",
           "mesh", "wall_s", "diagram"]


@dataclass(frozen=True)
class Case:
    dof: int
    contact: str

    @property
    def label(self) -> str:
        return f"{self.dof}-DOF, {self.contact} contact"

    @property
    def plot_name(self) -> str:
        return f"{NAME}-{self.dof}dof-{self.contact}.png"


def cases(dofs=None, contacts=None) -> list[Case]:
    """The page's cases (default: every DOF of :data:`DOFS`, each contact)."""
    return [Case(d, c) for d in (dofs or DOFS) for c in (contacts or CONTACTS)]


def mesh(quick: bool) -> Mesh:
    return Mesh.uniform(*(QUICK_MESH if quick else FULL_MESH))


def grid_text(quick: bool) -> str:
    m = mesh(quick)
    return (f"speed {SPEED_RANGE[0]:g} to {SPEED_RANGE[1]:g} km/h, equilibria every "
            f"{diagram.EQUILIBRIUM_STEP:g} km/h; collocation {m.N} intervals of degree {m.m}"
            + (f"; each branch at most {QUICK_POINTS} points" if quick else ""))



def solve(dof: int, contact: str, equations: str, quick: bool,
          plot_path: str | None) -> tuple[dict, float]:
    """One case's diagram record (JSON-safe) and its wall time; its plot if asked."""
    start = time.perf_counter()
    d = diagram.compute(dof, CREEP, Parameters(), SPEED_RANGE, equations, mesh(quick),
                        contact, max_points=QUICK_POINTS if quick else None)
    doc = json.loads(running.json_text(d.as_dict()))
    wall = time.perf_counter() - start
    if plot_path is not None:
        diagramplot.plot(d, plot_path)
    return doc, wall


def compute(todo: list[Case], quick: bool, jobs: int, equations: str = "paper",
            out: Path | None = None) -> dict[Case, tuple[dict, float]]:
    """Every case's diagram record and wall time; with ``out``, its plot written there
    (:attr:`Case.plot_name`). The cases run on ``jobs`` processes, the largest first
    (:class:`railhunt.studies.workers.Local`: none outlives the call)."""
    order = sorted(todo, key=lambda c: (-c.dof, c.contact != "flange"))
    args = [(c.dof, c.contact, equations, quick,
             None if out is None else str(out / c.plot_name)) for c in order]
    found = workers.Local(max(1, min(jobs, len(order)))).map(solve, args)
    by_case = dict(zip(order, found))
    return {c: by_case[c] for c in todo}


# --- the table -------------------------------------------------------------------------

def hopf_at_vcr(doc: dict) -> dict | None:
    """The Hopf point at the eigenvalue Vcr, if the first crossing is one."""
    v = doc["eigenvalue_vcr_kmh"]
    if v is None:
        return None
    return next((h for h in doc["hopf_points"]
                 if abs(h["speed_kmh"] - v) <= SAME_SPEED_KMH), None)


def ramp_die_out(doc: dict) -> tuple[float | None, str]:
    """The ramp's die-out speed and status, if the diagram holds a ramp."""
    r = doc.get("ramp")
    if not r:
        return None, "not run"
    v = r.get("die_out_kmh", r.get("speed_kmh"))
    return v, str(r.get("status", "died out" if v is not None else "no die-out speed"))


def branch_stops(doc: dict) -> str:
    return "; ".join(f"branch {b['branch']} from {b['from_hopf_kmh']:.2f} km/h stopped"
                     + ("" if b["stop_speed_kmh"] is None else f" at {b['stop_speed_kmh']:.2f} km/h")
                     + f": {b['stop_reason']}" for b in doc["branches"])


def row(case: Case, doc: dict, wall: float) -> dict:
    """The table's row of one case, every value from the diagram's record."""
    hopf = hopf_at_vcr(doc)
    ramp_v, ramp_status = ramp_die_out(doc)
    p = doc["parameters"]
    return {
        "case": case.label, "dof": case.dof, "creep": CREEP, "contact": doc["model"]["contact"],
        "R_m": p["R"], "phise_rad": p["phise"],
        "eigenvalue_vcr_kmh": doc["eigenvalue_vcr_kmh"],
        "criticality": "" if hopf is None else hopf["criticality"],
        "l1": None if hopf is None else hopf["l1"],
        "nonlinear_vcr_kmh": doc["nonlinear_vcr_kmh"],
        "nonlinear_vcr_at": doc["nonlinear_vcr_at"] or "",
        "nonlinear_vcr_note": doc["nonlinear_vcr_note"],
        "amplitude_at_nonlinear_vcr_m": doc["amplitude_at_nonlinear_vcr_m"],
        "amplitude_at_eigenvalue_vcr_m": doc["amplitude_at_eigenvalue_vcr_m"],
        "ramp_die_out_kmh": ramp_v, "ramp_status": ramp_status,
        "hopf_points": "; ".join(f"{h['speed_kmh']:.2f} km/h {h['criticality']} (l1 {h['l1']})"
                                 for h in doc["hopf_points"]),
        "folds": "; ".join(f"{f['speed_kmh']:.2f} km/h, {1e3 * f['amplitude_m']:.3f} mm"
                           for f in doc["folds"]),
        "branch_stops": branch_stops(doc),
        "lowest_stop_kmh": min((b["stop_speed_kmh"] for b in doc["branches"]
                                if b["stop_speed_kmh"] is not None), default=None),
        "mesh": f"{doc['mesh']['intervals']}x{doc['mesh']['degree']}",
        "wall_s": round(wall, 2), "diagram": case.plot_name,
    }


def rows(results: dict[Case, tuple[dict, float]]) -> list[dict]:
    return [row(c, doc, wall) for c, (doc, wall) in results.items()]


def _csv_value(v) -> str:
    return "" if v is None else (repr(v) if isinstance(v, float) else str(v))


def write_tables(out: Path, results: dict[Case, tuple[dict, float]]) -> None:
    """``nonlinear.csv`` (the table) and ``nonlinear.json`` (it, and every case's
    diagram record), each written atomically."""
    table = rows(results)
    journal.atomic_write(out / f"{NAME}.csv", journal.csv_text(
        COLUMNS, [{k: _csv_value(r[k]) for k in COLUMNS} for r in table]))
    doc = {"rows": table, "diagrams": [{"case": c.label, **d} for c, (d, _) in results.items()]}
    journal.atomic_write(out / f"{NAME}.json", running.json_text(doc, indent=1) + "\n")


def publish(stage: Path, out: Path, results: dict[Case, tuple[dict, float]]) -> None:
    """The page's files into ``out``: each case's plot from ``stage`` (where
    :func:`compute` drew it), the tables and ``nonlinear.png``."""
    for case in results:
        os.replace(stage / case.plot_name, out / case.plot_name)
    write_tables(out, results)
    plot_summary(out / f"{NAME}.png", rows(results))


# --- the plot and the report's page ----------------------------------------------------

def plot_summary(path: Path, table: list[dict]) -> None:
    """``nonlinear.png``: per case the eigenvalue Vcr, the nonlinear Vcr (or a note that
    it was not found), the lowest speed where a cycle branch stopped and the ramp's
    die-out speed."""
    fig, ax = pl.subplots(figsize=(7.8, 5.2))
    xs = list(range(len(table)))
    series = (("eigenvalue_vcr_kmh", "o", "eigenvalue Vcr"),
              ("nonlinear_vcr_kmh", "*", "nonlinear Vcr (lowest stable cycle)"),
              ("lowest_stop_kmh", "x", "lowest speed where a cycle branch stopped"),
              ("ramp_die_out_kmh", "^", "ramp: die-out speed"))
    speeds = [r[key] for r in table for key, _, _ in series if r[key] is not None]
    for key, marker, label in series:
        pts = [(x, r[key]) for x, r in zip(xs, table) if r[key] is not None]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker, ms=9, ls="none",
                label=label + ("" if pts else " (none)"),
                mfc="none" if marker == "^" else None)
    for x, r in zip(xs, table):
        if r["nonlinear_vcr_kmh"] is None and r["eigenvalue_vcr_kmh"] is not None:
            ax.annotate("nonlinear Vcr\nnot found", (x, r["eigenvalue_vcr_kmh"]),
                        xytext=(0, -42), textcoords="offset points", ha="center",
                        fontsize=7, color="C1")
    ax.set_xticks(xs, [f"{r['dof']}-DOF\n{r['contact']}" for r in table], fontsize=8)
    ax.set_xlim(-0.6, len(table) - 0.4)
    ax.set_ylim(min(speeds, default=SPEED_RANGE[0]) - 30,
                max(speeds, default=SPEED_RANGE[1]) + 15)
    ax.set_ylabel("speed (km/h)")
    ax.set_title(f"Nonlinear critical speed and eigenvalue Vcr\n({FIXED})", fontsize=9)
    pl.legend_below(ax, ncol=2)
    fig.tight_layout()
    pl.save(fig, path)


def _kmh(v) -> str:
    return "none in the range" if v is None else f"{v:.2f} km/h"


def _mm(v) -> str:
    return "none" if v is None else f"{1e3 * v:.3f} mm"


def _criticality(r: dict) -> str:
    return "no Hopf point at Vcr" if not r["criticality"] else \
        f"{r['criticality']} (l1 {r['l1']})"


def _nonlinear(r: dict) -> str:
    if r["nonlinear_vcr_kmh"] is not None:
        return f"{r['nonlinear_vcr_kmh']:.2f} km/h ({r['nonlinear_vcr_note']})"
    return f"not found: {r['nonlinear_vcr_note']}" + (
        f"; {r['branch_stops']}" if r["branch_stops"] else "")


def _ramp(r: dict) -> str:
    v = r["ramp_die_out_kmh"]
    return r["ramp_status"] if v is None else f"{v:.2f} km/h"


def summary_line(r: dict) -> str:
    """One case in a line, for the command's output."""
    return (f"eigenvalue Vcr {_kmh(r['eigenvalue_vcr_kmh'])}, {_criticality(r)}; nonlinear "
            f"Vcr {_nonlinear(r)}; ramp {_ramp(r)} ({r['wall_s']:.1f} s)")


def markdown(table: list[dict]) -> list[str]:
    """The page's body in report.md: the table, then each case's diagram."""
    lines = ["| case | eigenvalue Vcr | criticality | nonlinear Vcr | folds of cycles | "
             "amplitude of y_w11 at the eigenvalue Vcr | ramp die-out speed |",
             "|---|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in (
        r["case"], _kmh(r["eigenvalue_vcr_kmh"]), _criticality(r), _nonlinear(r),
        r["folds"] or "none", _mm(r["amplitude_at_eigenvalue_vcr_m"]), _ramp(r))) + " |"
        for r in table]
    lines += ["", f"![{NAME}]({NAME}.png)", ""]
    for r in table:
        lines += [f"![{r['case']}]({r['diagram']})", ""]
    return lines


def section(table: list[dict], quick: bool, command: str, wall: float,
            page_wall: float) -> dict:
    """The page's part of the report's record (as :func:`report.section` for figures),
    with its body in report.md."""
    intro = [f"Computed over: {grid_text(quick)}. Fixed: {FIXED}. Data: "
             f"[{NAME}.csv]({NAME}.csv), [{NAME}.json]({NAME}.json) (with every case's "
             f"diagram record). This page took {page_wall:.0f} s.", "",
             "Every value is the bifurcation diagram's (`python -m railhunt.bifurcation`; "
             "docs/nonlinear.md). The eigenvalue Vcr is the first "
             "crossing; its criticality is that of the Hopf point there (subcritical: "
             "l1 > 0, unstable cycles below Vcr). The nonlinear Vcr is the lowest speed with "
             "a stable limit cycle on any branch; where none is reached it is *not found*, "
             "with the reason and how each branch stopped (with tread contact a branch stops "
             "where a wheelset reaches the flange clearance, where that model no longer "
             "holds). The amplitude is half the peak-to-peak of y_w11 on the stable cycle at "
             "the eigenvalue Vcr. The ramp's die-out speed is shown where the diagram holds "
             "a ramp check.", ""]
    return {"title": TITLE, "heading": "The nonlinear critical speed", "grid": grid_text(quick),
            "fixed": FIXED, "command": command, "wall_s": round(wall, 1),
            "page_wall_s": round(page_wall, 1), "claims": [], "rows": table,
            "body": intro + markdown(table)}
