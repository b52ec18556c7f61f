"""The search's guard against missed crossings at scale: the full search against the
compiled dense 1 km/h scan on random designs (half over the figures' ranges, half
across the whole parameter table: ``tests/helpers.py``), with the eigen-analyses it
took. Run it after changing a step rule of the march (``railhunt/linear/march.py``) or the
model: every crossing of the scan must be found. Also on its own::

    python -m benchmarks.guard [DESIGNS]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from benchmarks.common import REPO

sys.path.insert(0, str(REPO / "tests"))
from helpers import dense_compiled, missed_crossings, random_design, table_design  # noqa: E402


def check(designs: int, first: bool = False, seed: int = 777) -> dict:
    """Misses, eigen-analyses and the search's time over ``designs`` random designs
    (with ``first``, only the first crossing to instability is compared)."""
    from railhunt.linear.analysis import EquilibriumError
    from railhunt.linear.search import critical_speed
    rng, rng2 = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    out = {"designs": 0, "misses": [], "analyses": 0, "search_s": 0.0}
    for i in range(designs):
        dof, creep, params = table_design(rng) if i % 2 else random_design(rng2)
        dense = dense_compiled(dof, creep, params)
        try:
            t = time.perf_counter()
            r = critical_speed(dof, creep, params, first=first)
            out["search_s"] += time.perf_counter() - t
        except EquilibriumError:
            continue
        if dense[0] is None:
            continue
        out["designs"] += 1
        out["analyses"] += r.evaluations
        missed = missed_crossings(r, dense)
        if first:  # the search stopped at its critical speed: only crossings below it
            missed = [b for b in missed if r.vcr_kmh is None or b < r.vcr_kmh]
        if missed:
            out["misses"].append((dof, creep, params, missed))
    return out


def bench_guard(rep, quick: bool) -> None:
    print("the guard: the search against the dense 1 km/h scan on random designs")
    n = 8 if quick else 400  # --quick: a smoke run (tests/test_runtime.py is the check)
    for first in (False, True):
        res = check(n, first)
        tag = "first" if first else "full"
        rep.add(f"guard_{tag}_designs", res["designs"], "designs",
                "with an equilibrium at 10 km/h (half figures' ranges, half the whole table)")
        rep.add(f"guard_{tag}_misses", len(res["misses"]), "designs",
                "with a crossing of the dense scan the search missed (must be 0)")
        rep.add(f"guard_{tag}_analyses_per_design", res["analyses"] / max(res["designs"], 1),
                "eigen-analyses", ("--first" if first else "every interval to 700 km/h"))
        assert not res["misses"], res["misses"][:3]


def main(argv: list[str] | None = None) -> int:
    import argparse
    ap = argparse.ArgumentParser(
        prog="python -m benchmarks.guard",
        description="The search against the compiled dense 1 km/h scan on random designs "
                    "(half the figures' ranges, half the whole table): missed crossings "
                    "(must be 0) and eigen-analyses per design, full and --first.")
    ap.add_argument("designs", nargs="?", type=int, default=400,
                    help="how many random designs (default 400)")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if args.designs < 1:
        ap.error("DESIGNS must be a positive whole number")
    n = args.designs
    for first in (False, True):
        res = check(n, first)
        print(f"{'--first' if first else 'full'}: {res['designs']} designs, "
              f"{len(res['misses'])} with missed crossings, "
              f"{res['analyses'] / max(res['designs'], 1):.1f} eigen-analyses each, "
              f"{1e3 * res['search_s'] / max(res['designs'], 1):.2f} ms per search")
        for dof, creep, params, missed in res["misses"][:10]:
            print(f"  missed {missed} on {dof}-DOF {creep} {params}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
