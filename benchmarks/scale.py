"""The exact engine at 10^5 states: whole ``fdiv`` commands on large sparse problems, timed, with peak memory.

Problems: the 300x300 gridworld (90,000 states, T = 200; sparse transitions, 4^90,000 policies) and a random
sparse MDP file of 20,000 states, 4 actions and 10 successors per pair (T = 100, written here with
:func:`tabular_fdiv.random_sparse_mdp` and ``mdp_to_json``, 33 MB).  Commands: ``occupancy``, ``divergence
--learner uniform`` (trajectory kl, rkl, hellinger, and every divergence at the state-action level) and the
time-indexed rkl optimum (``optimize --level trajectory --time-indexed``), each in a fresh process; the
goal is under 10 s and 1.5 GB peak resident memory each.  ``--quick``: a 60x60 grid and a 2,000-state file.

Run: ``python benchmarks/scale.py [--quick] [--json]``.  Times are one run on the machine it runs on.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

PROBE = ("import resource, sys\nsys.argv = ['fdiv'] + {args!r}\nfrom tabular_fdiv_cli.app import main\n"
         "try:\n    main()\nexcept SystemExit as e:\n    code = e.code\nelse:\n    code = 0\n"
         "sys.stderr.write('\\nPEAK_KB %d EXIT %s' % (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, code))")

GOAL_S, GOAL_MB = 10.0, 1536.0


def run(args: list[str]) -> dict[str, Any]:
    """One command in a fresh process: wall seconds, peak resident MiB, exit status, output bytes."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", PROBE.format(args=args)], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    tail = done.stderr.rsplit("PEAK_KB", 1)
    peak_kb, code = (tail[1].split() + ["?", "?"])[0], tail[1].split()[-1] if len(tail) > 1 else "?"
    return {"seconds": seconds, "peak_mib": int(peak_kb) / 1024 if peak_kb.isdigit() else float("nan"),
            "exit": code, "stdout_bytes": len(done.stdout), "error": tail[0].strip()[-300:] if code != "0" else ""}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 60x60 grid and a 2,000-state file (for the tests)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from tabular_fdiv import random_sparse_mdp
    from tabular_fdiv.problems.files import mdp_to_json

    side, n_file = (60, 2000) if args.quick else (300, 20_000)
    grid = ["--env", "gridworld", "--rows", str(side), "--cols", str(side), "--horizon", "200"]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "sparse.json"
        rng = np.random.default_rng(0)
        m = random_sparse_mdp(rng, n_file, 4, 100, successors=10)
        doc = mdp_to_json(m, {"expert": rng.dirichlet(np.ones(4), n_file)})
        doc |= {"expert": "expert", "class": {"kind": "deterministic", "noise": "uniform", "eps": 0.1}}
        path.write_text(json.dumps(doc))
        problems = {f"gridworld {side}x{side}, T = 200": grid, f"random sparse file, {n_file} states, T = 100":
                    ["--mdp", str(path)]}
        commands = {
            "occupancy": ["occupancy", "--json"],
            "divergence (trajectory kl, rkl, hellinger)": ["divergence", "--learner", "uniform", "--divergence",
                                                           "kl,rkl,hellinger", "--json"],
            "divergence (all, state-action level)": ["divergence", "--learner", "uniform", "--json"],
            "time-indexed rkl optimum": ["optimize", "--divergence", "rkl", "--level", "trajectory",
                                         "--time-indexed", "--json"],
        }
        report: dict[str, Any] = {"goal": {"seconds": GOAL_S, "peak_mib": GOAL_MB}, "rows": {}}
        for pname, pargs in problems.items():
            for cname, cargs in commands.items():
                r = run(cargs[:1] + pargs + cargs[1:])
                r["met"] = r["exit"] == "0" and r["seconds"] < GOAL_S and r["peak_mib"] < GOAL_MB
                report["rows"][f"{pname}: {cname}"] = r
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print("| problem: command | seconds | peak memory | goal (< 10 s, < 1.5 GB) |")
    print("|---|---|---|---|")
    for name, r in report["rows"].items():
        status = "met" if r["met"] else f"not met (exit {r['exit']}) {r['error']}"
        print(f"| {name} | {r['seconds']:.1f} s | {r['peak_mib']:.0f} MiB | {status} |")


if __name__ == "__main__":
    main()
