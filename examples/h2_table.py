"""H2 over its readings: the verdict matrix the README quotes.

The paper's H2: "the sample-based estimator for KL and JS underestimates the
divergence more than RKL".  ``tabular_fdiv.paper.h2.h2_study`` evaluates it under
every reading of the choices the paper leaves open (environment, where the
estimator is boxed -- phi itself or V with phi = g_f(V) -- the box size,
in-sample or held-out evaluation, all policies or the preferred 1 percentile,
relative bias or the figure's normalised axes), with 95% stratified bootstrap
intervals over repetitions and the spread over seeds 0-4; the gridworld's whole
65,536-policy class is evaluated (closed-form boxed estimators, vectorised).
A cell holds when the interval of ``stat_d - stat_rkl`` lies below 0.

Run: ``python examples/h2_table.py [--quick] [--figure PATH]`` (prints a
markdown table, deterministic for the fixed seeds; the run time goes to stderr).
"""

from __future__ import annotations

import argparse
import sys
import time

from tabular_fdiv.paper.h2 import h2_matrix_figure, h2_study, h2_study_quick


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="3 seeds, 4,096 gridworld policies; undecided where unsure")
    ap.add_argument("--figure", default=None, help="also save the verdict-matrix heat map here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    study = h2_study_quick() if args.quick else h2_study()
    s = study.settings
    pol = ", ".join(f"{e} {v['evaluated']} of {v['class']}" for e, v in s["policies"].items())
    rep = ", ".join(f"{e} {r}" for e, r in s["repeats"].items())
    print(f"Seeds {', '.join(map(str, s['seeds']))}; N = {s['samples']} i.i.d. state-action pairs; repetitions: {rep}; "
          f"policies: {pol}; {s['resamples']} bootstrap resamples per seed; {s['level']:.0%} intervals.")
    print()
    print(study.markdown())
    if args.figure:
        h2_matrix_figure(study).savefig(args.figure, dpi=150)
    print(f"h2_table: {time.perf_counter() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
