"""H3 (section 6.1): many seeds and initial angles per algorithm; the share of runs that collapse.

Collapse is judged by the problem's mode classifier
(:meth:`~tabular_fdiv.problem.Problem.classify`); problems without one report
``collapsed: None``.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

import numpy as np

from ..learning import CURVE, Progress, f_vim_exact_batch, get_algorithm, train
from ..parametric import divergence_values
from ..problem import Problem
from ..resources import FLOAT, require

__all__ = ["h3_experiment"]


def h3_experiment(problem: Problem, *, algos: Sequence[str] = ("rkl-vim", "js-vim", "kl-vim"),
                  seeds: int = 20, iterations: int = 200, samples: int = 500, exact: bool = True,
                  mapping: str | None = None, lr: float = 0.5, vectorise: bool = True,
                  progress: Progress | None = None) -> dict[str, dict[str, Any]]:
    """Many seeds (each a random initial angle and its own samples) per algorithm: how many collapse.

    Exact f-VIM runs are vectorised over seeds (:func:`f_vim_exact_batch`, the
    same initial angles as the per-seed runs); ``vectorise=False`` loops.

    Returns:
        ``{algo: {"collapsed": fraction, "modes": {mode: count}, "runs": n,
        "final": [{"seed", "collapsed", "mode", "share", "divergences"}]}}``.
    """
    out: dict[str, dict[str, Any]] = {}
    dim = problem.family(mapping=mapping).dim
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    require("seeds", float(seeds) * (dim * (int(iterations) + 2) + 2 * T * S * A + 6 * S * A) * FLOAT
            + float(seeds) * len(algos) * 1024, f"{seeds} runs per algorithm ({len(algos)} algorithms)")
    per = int(iterations)  # work units per algorithm: iterations (vectorised) or seeds x iterations
    total = len(algos) * per

    def tick(k: int, algo: str) -> Progress:
        return lambda done, of, _stage: progress(k * per + round(done * per / max(of, 1)), total, algo)

    for k, algo in enumerate(algos):
        runs = []
        if exact and algo in ("kl-vim", "rkl-vim", "js-vim") and vectorise:
            family = problem.family(mapping=mapping)
            inits = np.stack([np.random.default_rng(s).uniform(-math.pi, math.pi, size=family.dim)
                              for s in range(int(seeds))])
            final, _, _ = f_vim_exact_batch(problem, algo[:-4], inits, iterations=iterations, lr=lr, mapping=mapping,
                                            progress=None if progress is None else tick(k, algo))
            for seed, th in enumerate(final):
                pi = family.policy(th)
                c, mode, share = problem.classify(pi)
                runs.append({"seed": seed, "collapsed": c, "mode": mode if c else None, "share": share,
                             "divergences": divergence_values(problem, pi, CURVE)})
            out[algo] = _h3_summary(runs)
            continue
        for seed in range(int(seeds)):
            a = get_algorithm(algo)
            kw: dict[str, Any] = {"iterations": iterations, "samples": samples, "seed": seed, "exact": exact,
                                  "mapping": mapping, "lr": lr}
            r = train(problem, algo, **{o: v for o, v in kw.items() if o in a.options})
            if progress is not None:
                progress(k * per + round((seed + 1) * per / int(seeds)), total, algo)
            runs.append({"seed": seed, "collapsed": r.collapsed, "mode": r.mode, "share": r.share,
                         "divergences": r.history[-1]["divergences"]})
        out[algo] = _h3_summary(runs)
    return out


def _h3_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    modes: dict[str, int] = {}
    for r in runs:
        if r["mode"]:
            modes[r["mode"]] = modes.get(r["mode"], 0) + 1
    labelled = [r["collapsed"] for r in runs if r["collapsed"] is not None]
    return {"collapsed": float(np.mean(labelled)) if labelled else None, "modes": modes, "runs": len(runs),
            "final": runs}
