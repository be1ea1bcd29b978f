"""Benchmark: the gridworld class (65,536 policies), every registry divergence, state-action level.

Times the batched engine (:func:`tabular_fdiv.analysis.evaluate.evaluate_class`) against
two per-policy loops measured in the same run, each computing only one
divergence (KL via ``scipy.special.rel_entr``):

* ``loop_api``: the straightforward loop a user writes with the public API,
  ``state_action_distribution(mdp, pi)`` then ``rel_entr(p, q).sum()`` per policy;
* ``loop_bare``: a hand-trimmed numpy loop (no validation, matrix products per
  policy), the fastest per-policy code we could write;

and, for the same work as the engine, ``loop_all``: the API loop computing
every registry divergence per policy.

Prints the ratios and the peak memory of each (tracemalloc).  Run:
``python benchmarks/enumerate.py [--repeat 3] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import tracemalloc

import numpy as np
from scipy.special import rel_entr

from tabular_fdiv import DIVERGENCES, gridworld
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.occupancy import state_action_distribution


def timed(fn, repeat):
    """Best wall time of ``repeat`` untraced runs, then the peak of one traced run."""
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return best, peak, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--loop-policies", type=int, default=None,
                    help="time the loops on the first N policies only and scale to the class "
                         "(default: the whole class)")
    args = ap.parse_args()

    g = gridworld()
    mdp, expert, pols = g.mdp, g.expert, g.policies.pi
    p = state_action_distribution(mdp, expert)

    def batched():
        return evaluate_class(g)

    def loop_api():
        return np.array([rel_entr(p, state_action_distribution(mdp, pi)).sum() for pi in loop_pols])

    def loop_all():
        out = []
        for pi in loop_pols:
            q = state_action_distribution(mdp, pi)
            out.append([d(p, q, axis=None) for d in DIVERGENCES.values()])
        return np.array(out)

    P, rho0, T = mdp.P, mdp.rho0, mdp.horizon
    n_loop = len(pols) if args.loop_policies is None else max(1, min(args.loop_policies, len(pols)))
    scale = len(pols) / n_loop
    loop_pols = pols[:n_loop]

    def loop_bare():
        out = np.empty(len(loop_pols))
        for i, pi in enumerate(loop_pols):
            M = np.einsum("sa,sat->st", pi, P)
            rho, acc = rho0.copy(), np.zeros_like(rho0)
            for _ in range(T):
                acc += rho
                rho = rho @ M
            out[i] = rel_entr(p, (acc / T)[:, None] * pi).sum()
        return out

    t_b, m_b, res = timed(batched, args.repeat)
    t_a, m_a, kl_a = timed(loop_api, 1)
    t_l, m_l, kl_l = timed(loop_bare, 1)
    t_all, m_all, all_l = timed(loop_all, 1)
    assert np.allclose(res.values["kl"][:n_loop], kl_a, rtol=1e-12) and np.allclose(kl_a, kl_l, rtol=1e-12)
    assert np.allclose(np.stack(list(res.values.values()), axis=1)[:n_loop], all_l, rtol=1e-12)
    t_a, t_l, t_all = t_a * scale, t_l * scale, t_all * scale
    report = {
        "policies": len(pols), "divergences": len(DIVERGENCES), "loop_policies_timed": n_loop,
        "batched_s": t_b, "loop_api_s": t_a, "loop_bare_s": t_l, "loop_all_s": t_all,
        "speedup_vs_loop_api": t_a / t_b, "speedup_vs_loop_bare": t_l / t_b,
        "speedup_vs_loop_all": t_all / t_b,
        "peak_mib": {"batched": m_b / 2**20, "loop_api": m_a / 2**20, "loop_bare": m_l / 2**20,
                     "loop_all": m_all / 2**20},
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.machine()},
    }
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"gridworld class: {len(pols)} policies; batched computes all {len(DIVERGENCES)} divergences, "
          f"the loops one (kl)" + (f"; loops timed on {n_loop} policies and scaled" if scale > 1 else ""))
    print(f"  batched     {t_b:8.3f} s   peak {m_b / 2**20:7.1f} MiB")
    print(f"  loop_api    {t_a:8.3f} s   peak {m_a / 2**20:7.1f} MiB   ratio {t_a / t_b:6.1f}x")
    print(f"  loop_bare   {t_l:8.3f} s   peak {m_l / 2**20:7.1f} MiB   ratio {t_l / t_b:6.1f}x")
    print(f"  loop_all    {t_all:8.3f} s   peak {m_all / 2**20:7.1f} MiB   ratio {t_all / t_b:6.1f}x"
          f"   (every divergence per policy: the engine's work)")


if __name__ == "__main__":
    main()
