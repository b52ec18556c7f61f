"""The first ten minutes of a new user, measured: ``python -m benchmarks.fresh``.

    python -m benchmarks.fresh [--out benchmarks/results.json] [--skip-test]

From a fresh clone of this repository's HEAD into a temporary folder:

1. ``make install``: the virtual environment (``python -m venv`` and pip, from the
   package index or the wheels pip is pointed at), reported on its own;
2. ``make run`` with an empty numba cache (the clone has none): the default sweep's cold
   start, then again warm;
3. ``make test`` with an empty numba cache (every ``__pycache__`` of the clone removed),
   then again warm.

Each figure is one wall time (the machine's other load shows in it: run it on a quiet
machine, and repeat to see the spread). The metrics go into ``--out`` (the results of
``make bench``) beside the others, replacing the ones of an earlier run of this
command; ``python -m benchmarks --fresh`` runs it with the rest (it takes some 15
minutes, so ``make bench`` leaves it out unless asked).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.common import REPO, machine

PREFIX = "fresh_"


def _env() -> dict:
    """The environment of a new user's shell: no numba cache redirection, no PYTHONPATH."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith("NUMBA_") and k not in ("PYTHONPATH", "VIRTUAL_ENV")}


def _timed(args, cwd: Path, log: Path) -> float:
    """Wall time of ``args`` in ``cwd`` (its output appended to ``log``); raises on a
    failure, with the end of the log."""
    start = time.perf_counter()
    with open(log, "a") as fh:
        fh.write(f"$ {' '.join(args)}\n")
        fh.flush()
        done = subprocess.run(args, cwd=cwd, env=_env(), stdout=fh, stderr=subprocess.STDOUT)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        tail = "\n".join(log.read_text().splitlines()[-30:])
        raise RuntimeError(f"{' '.join(args)} failed ({done.returncode}):\n{tail}")
    return elapsed


def _clear_numba_cache(root: Path) -> None:
    for cache in root.rglob("__pycache__"):
        if ".venv" not in cache.parts:
            shutil.rmtree(cache)


def measure(skip_test: bool = False, log=print) -> list[dict]:
    """The metrics of one fresh clone (name, value, unit, note)."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, check=True,
                          capture_output=True, text=True).stdout.strip()
    out = []

    def add(name, value, note):
        out.append({"name": PREFIX + name, "value": value, "unit": "s", "note": note})
        log(f"  {PREFIX + name:<40} {value:10.1f} s  {note}")

    with tempfile.TemporaryDirectory(prefix="railhunt-fresh-") as tmp:
        clone, logfile = Path(tmp) / "railhunt", Path(tmp) / "log.txt"
        _timed(["git", "clone", "--quiet", "--no-checkout", str(REPO), str(clone)], Path(tmp),
               logfile)
        _timed(["git", "checkout", "--quiet", head], clone, logfile)
        add("venv_s", _timed(["make", "install"], clone, logfile),
            f"make install: python -m venv, pip install -e '.[test]' and byte-compiling "
            f"({head[:10]})")
        add("make_run_cold_s", _timed(["make", "run"], clone, logfile),
            "make run (the default sweep) from an empty numba cache, venv made (target <= 40)")
        add("make_run_warm_s", _timed(["make", "run"], clone, logfile), "make run again")
        if not skip_test:
            _clear_numba_cache(clone)
            add("make_test_cold_s", _timed(["make", "test"], clone, logfile),
                "make test from an empty numba cache, venv made (target <= 480 with the "
                "venv's time)")
            add("make_test_warm_s", _timed(["make", "test"], clone, logfile),
                "make test again (target <= 180)")
            first = next(m["value"] for m in out if m["name"] == PREFIX + "make_test_cold_s")
            venv = next(m["value"] for m in out if m["name"] == PREFIX + "venv_s")
            add("clone_to_tested_s", venv + first,
                "a fresh clone's make test, the venv's creation included (target <= 480)")
    return out


def record(metrics: list[dict], path: Path) -> None:
    """Put ``metrics`` into the results file ``path`` (replacing this command's earlier
    ones; the file is made if there is none)."""
    doc = json.loads(path.read_text()) if path.is_file() else {
        "quick": False, "machine": machine(), "metrics": [], "wall_s": 0.0,
        "command": "python -m benchmarks.fresh"}
    doc["metrics"] = [m for m in doc["metrics"] if not m["name"].startswith(PREFIX)] + metrics
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    os.replace(tmp, path)


def bench_fresh(rep, skip_test: bool = False) -> None:
    """The fresh-clone metrics in a ``python -m benchmarks`` run."""
    print("a fresh clone: venv, make run and make test from an empty numba cache")
    for m in measure(skip_test, log=lambda *_: None):
        rep.add(m["name"], m["value"], m["unit"], m["note"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.fresh", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results.json")
    ap.add_argument("--skip-test", action="store_true",
                    help="measure the venv and make run only (some 3 minutes)")
    args = ap.parse_args(argv)
    try:
        metrics = measure(args.skip_test)
    except (RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    record(metrics, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
