"""The figures' report: ``DIR/report.md`` for people, ``DIR/report.json`` its record.

The report covers every figure in the folder, not only those of the last run: a run
of some figures (``--only fig4``) into a folder that holds a report merges into it,
replacing the sections of the figures it computed and keeping the others, when the
record says they were made with the same settings (quick or full grids, equation set,
model hash: then the kept sections are exactly what a full run would give). With
other settings, or with a ``report.md`` that has no record, a partial run is refused
before anything is computed; a run of all figures always writes a fresh report.
"""

from __future__ import annotations

import json
import os
import platform
from importlib.metadata import version
from pathlib import Path

from railhunt.figures.cases import ALL, FIG4_TITLE, FIGURES, MODELS, NONLINEAR, fig4_grid_text
from railhunt.figures.claims import Claim
from railhunt.model import kernels
from railhunt.model.params import ParameterError, Parameters

REPORT = "report.md"
RECORD = "report.json"
FORMAT = 1


def settings(quick: bool, equations: str, contact: str = "tread",
             profile: dict | None = None) -> dict:
    """What must agree for two runs' figures to share a report (the contact model only
    where it is not the paper's tread contact, and the profile geometry only where it is
    not the default S1002 on 60E1, so earlier records still merge); ``profile``: the
    record of ``--contact profile``'s geometry (``Parameters.profile_record()``: its
    spec and its profiles' digests, since a file's name does not say what is in it)."""
    out = {"quick": quick, "equations": equations,
           "model_hash": kernels.manifest()["source_hash"]}
    if contact != "tread":
        out["contact"] = contact
    if profile is not None and not _default_geometry(profile):
        out["profile"] = profile
    return out


#: what makes a profile geometry the same as another (its names aside)
_GEOMETRY_KEYS = ("geometry", "smoothing_mm", "range_mm", "sha256")


def _default_geometry(record: dict) -> bool:
    """Whether the geometry ``record`` is S1002 on 60E1 with the default smoothing and
    range, whatever it was called ("UIC60", a file of the same points)."""
    from railhunt.wheelrail.vehicle import ProfileContact
    default = Parameters(profile=ProfileContact()).profile_record()
    return all(record.get(k) == default.get(k) for k in _GEOMETRY_KEYS)


#: what names a geometry's profiles, not what they are (their digests say that)
_PROFILE_NAMES = ("wheel_left", "wheel_right", "rail_left", "rail_right")


def _comparable(s: dict) -> dict:
    """Settings ``s`` as two runs must agree on them: a profile by its points, not by
    how it was named ("60E1" or "UIC60", a relative or an absolute path)."""
    g = s.get("profile")
    if not isinstance(g, dict) or "sha256" not in g:
        return s
    return {**s, "profile": {k: v for k, v in g.items() if k not in _PROFILE_NAMES}}


def _profile_differences(old: dict, now: dict) -> list[str]:
    """The profiles whose points differ between settings ``old`` and ``now``, in words
    (named alike, they say nothing in :func:`_describe`)."""
    a = (old.get("profile") or {}).get("sha256") or {}
    b = (now.get("profile") or {}).get("sha256") or {}
    return [f"the points of the {side.replace('_', ' ')} profile differ (sha256 "
            f"{b[side][:12]} now, {a[side][:12]} then)"
            for side in _PROFILE_NAMES if side in a and side in b and a[side] != b[side]]


def _pair(left: str, right: str) -> str:
    return left if left == right else f"{left} (left) / {right} (right)"


def contact_text(s: dict) -> str:
    """The contact of settings ``s`` in words ("" for the paper's tread contact)."""
    contact = s.get("contact", "tread")
    if contact == "tread":
        return ""
    g = s.get("profile")
    if contact != "profile":
        return f"{contact} contact"
    if g is None:
        return "profile contact (S1002 on 60E1)"
    table = f"smoothing {g['smoothing_mm']:g} mm, table range {g['range_mm']:g} mm"
    if g["geometry"] != "profiles":
        return f"profile contact ({g['geometry']}, {table})"
    return (f"profile contact ({_pair(g['wheel_left'], g['wheel_right'])} on "
            f"{_pair(g['rail_left'], g['rail_right'])}, {table})")


def _describe(s: dict) -> str:
    return (("quick grids" if s.get("quick") else "full grids")
            + f", {s.get('equations')} equations, {contact_text(s) or 'tread contact'}, "
            f"model hash {str(s.get('model_hash'))[:12]}")


def existing(out: Path, names: list[str], now: dict) -> dict | None:
    """The record a run of ``names`` merges into, or None for a fresh report.

    Raises:
        ParameterError: a partial run that cannot be merged into the folder's report.
    """
    if set(names) >= set(ALL):
        return None
    record_path, report_path = out / RECORD, out / REPORT
    only = ",".join(names)
    if not record_path.exists():
        if report_path.exists():
            raise ParameterError(
                f"{report_path} has no record {RECORD} to merge --only {only} into: run "
                f"all figures into {out}, or give another --out")
        return None
    try:
        record = json.loads(record_path.read_text(encoding="utf-8"))
        old = record["settings"]
        if not isinstance(record["figures"], dict) or not isinstance(old, dict):
            raise TypeError("no figures" if isinstance(old, dict) else "no settings")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ParameterError(f"{record_path} cannot be read ({exc}): run all figures into "
                             f"{out}, or give another --out") from None
    if record.get("format") != FORMAT or _comparable(old) != _comparable(now):
        changed = "".join(f"; {d}" for d in _profile_differences(old, now))
        raise ParameterError(
            f"{out} holds figures made with other settings ({_describe(old)}; this run: "
            f"{_describe(now)}{changed}); --only {only} would mix them in one report: run "
            f"all figures into {out}, or give another --out")
    return record


def section(name: str, quick: bool, claims: list[Claim], command: str, wall: float) -> dict:
    """One figure's part of the record."""
    if name == "fig4":
        title, grid, fixed = FIG4_TITLE, fig4_grid_text(quick), "Appendix values, 6250 m curve"
    else:
        f = FIGURES[name]
        title, grid, fixed = f.title, f.grid_text(quick), f.fixed_text()
    return {"title": title, "grid": grid, "fixed": fixed, "command": command,
            "wall_s": round(wall, 1), "claims": [c.as_dict() for c in claims]}


def merged(old: dict | None, now: dict, sections: dict, across: list[Claim] | None,
           command: str, wall: float, note_118: str) -> dict:
    """The record after this run: its sections over the old ones (``across``: the
    claims across figures if this run decided them, else the old ones are kept)."""
    figures = dict(old["figures"]) if old else {}
    figures.update(sections)
    keep_across = old.get("across") if old else None
    return {
        "format": FORMAT, "settings": now,
        "figures": {n: figures[n] for n in ALL if n in figures},
        "across": ({"command": command, "wall_s": round(wall, 1),
                    "claims": [c.as_dict() for c in across]} if across else keep_across),
        "note_118": note_118,
        "environment": {"cores": os.cpu_count(), "python": platform.python_version(),
                        "numpy": version("numpy"), "numba": version("numba")},
    }


def claims_of(record: dict) -> list[Claim]:
    """Every claim in the record, figure by figure, then those across figures."""
    out = [Claim(**c) for s in record["figures"].values() for c in s["claims"]]
    if record.get("across"):
        out += [Claim(**c) for c in record["across"]["claims"]]
    return out


def _made_by(record: dict) -> str:
    runs: dict[tuple, list[str]] = {}
    for name, s in record["figures"].items():
        runs.setdefault((s["command"], s["wall_s"]), []).append(name)
    if record.get("across"):
        a = record["across"]
        runs.setdefault((a["command"], a["wall_s"]), [])
    if len(runs) == 1:
        (command, wall), = runs
        return f"Made by `{command}` in {wall:.0f} s"
    return "Made by " + " and ".join(
        f"`{command}` ({', '.join(names) or 'the claims across figures'}; {wall:.0f} s)"
        for (command, wall), names in runs.items())


def render(record: dict) -> str:
    """report.md from the record."""
    s, env = record["settings"], record["environment"]
    claim_list = claims_of(record)
    pages = [t for n, t in ((NONLINEAR, "the nonlinear critical speed"),
                            (MODELS, "the model options beyond the paper"))
             if n in record["figures"]]
    title = "# railhunt and the paper's Figures 4 to 11" + (
        f", and {pages[0]}" if len(pages) == 1 else
        f", {', '.join(pages[:-1])} and {pages[-1]}" if pages else "")
    lines = [title, "",
             _made_by(record) + f" on {env['cores']} cores (Python {env['python']}, numpy "
             f"{env['numpy']}, numba {env['numba']}; model hash `{s['model_hash'][:12]}`)."
             + (" **Quick mode: coarse grids.**" if s["quick"] else ""), "",
             f"Every value is what railhunt's model gives (docs/model.md, `{s['equations']}` "
             f"equations{', ' + contact_text(s) if contact_text(s) else ''}, "
             "Appendix A values except as each caption says; assumed values Icy, "
             "hc, Cpx, Cpy, g at their defaults). Vcr is the lowest speed in 10-700 km/h at "
             "which the largest real part of the eigenvalues becomes positive (the paper's "
             "rule). A point marked x has a car-body mode as its first instability "
             "(low-speed car-body instabilities come before bogie hunting there); a "
             "triangle marks a flange-clearance or creep-saturation flag at Vcr. Every "
             "point is drawn: hollow on a dotted line at 700 km/h where nothing crosses "
             "(stable up to 700 km/h), a star where the equilibrium branch ends (creep saturation) before "
             "any instability. Curves that coincide (within 0.5 km/h) are drawn nested and "
             "named so in the legend. The verdicts compare the paper's words with our "
             "numbers: *agrees* (all, or for 'most'/'generally' at least 70 % of the "
             "decided points), *partly*, *disagrees*.", ""]
    counts = {v: sum(1 for c in claim_list if c.verdict == v)
              for v in ("agrees", "partly", "disagrees", "undecided")}
    lines += ["## Summary", ""]
    if claim_list:
        lines += [f"{len(claim_list)} claims: " + ", ".join(
                      f"{n} {v}" for v, n in counts.items() if n) + ".", "",
                  "| figure | claim | verdict |", "|---|---|---|"]
        lines += [f"| {c.figure} | {c.text} | {c.verdict} |" for c in claim_list]
    else:  # pages without claims of the paper (--only nonlinear, --only models)
        lines += ["No claim of the paper is decided on the pages computed."]
    lines += ["", "## The 118 km/h statement (Section 4)", "", record["note_118"], ""]
    for name, sec in record["figures"].items():
        if "body" in sec:  # a page of its own layout (railhunt.figures.nonlinear, .models)
            lines += [f"## {sec['heading']}", "", *sec["body"]]
            continue
        lines += [f"## {name[:3].title()}. {name[3:]}: {sec['title']}", "",
                  f"![{name}]({name}.png)", "",
                  f"Axis range (ours): {sec['grid']}. Fixed: {sec['fixed']}. "
                  f"Data: [{name}.csv]({name}.csv).",
                  "", "| claim | verdict | evidence |", "|---|---|---|"]
        lines += [f"| {c['text']} | {c['verdict']} | {c['evidence']} |" for c in sec["claims"]]
        lines.append("")
    if record.get("across"):
        lines += ["## Across figures and the Conclusions", "",
                  "| claim | verdict | evidence |", "|---|---|---|"]
        lines += [f"| {c['text']} | {c['verdict']} | {c['evidence']} |"
                  for c in record["across"]["claims"]]
        lines.append("")
    return "\n".join(lines)


def write(out: Path, record: dict) -> Path:
    """Write the record and report.md, each atomically; return report.md's path."""
    for name, text in ((RECORD, json.dumps(record, indent=1, allow_nan=False) + "\n"),
                       (REPORT, render(record))):
        tmp = out / (name + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, out / name)
    return out / REPORT
