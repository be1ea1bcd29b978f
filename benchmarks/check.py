"""Benchmark: ``fdiv check`` throughput, time per claim at 200 random MDPs.

Each claim is run alone (its own trajectory enumeration), so the per-claim
times add up to more than one joint run, which shares the enumeration between
claims; both are printed.  Run: ``python benchmarks/check.py [--cases 200] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import time

from tabular_fdiv.analysis.check import CLAIM_IDS, run_checks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    per = {}
    for cid in CLAIM_IDS:
        t0 = time.perf_counter()
        res = run_checks([cid], cases=args.cases, seed=args.seed)
        per[cid] = {"seconds": time.perf_counter() - t0, "pairs": len(res),
                    "failing": sum(not r.holds for r in res)}
    t0 = time.perf_counter()
    run_checks(None, cases=args.cases, seed=args.seed)
    joint = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"cases": args.cases, "per_claim": per, "joint_seconds": joint}, indent=2))
        return
    print(f"fdiv check, {args.cases} random MDPs + the paper's environments (seed {args.seed})")
    for cid, r in per.items():
        print(f"  {cid:28s} {r['seconds']:6.2f} s  ({r['pairs']} pairs, {r['failing']} failing, "
              f"counterexample search included)")
    print(f"  all claims in one run       {joint:6.2f} s  (budget: 60 s)")


if __name__ == "__main__":
    main()
