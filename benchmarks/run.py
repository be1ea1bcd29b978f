"""All benchmarks in one run: each path against a baseline measured in the same run.

Prints a table of times, ratios and peak memory (tracemalloc, one extra run):

* ``enumerate``: the gridworld class (65,536 policies, every registry divergence,
  state-action level) against the straightforward per-policy API loop (one
  divergence) and against a roofline estimate (the floating-point work divided
  by numpy throughputs measured here);
* ``dp_vs_enumeration``: trajectory-level kl, rkl, jeffreys, hellinger, pearson,
  neyman and alpha by recursion against trajectory enumeration, on the 3x3
  gridworld at the largest horizon enumeration reaches;
* ``dp_10x10_T100``: the same recursions alone on a 10x10 grid at T = 100 (goal < 50 ms);
* ``optimum_vs_enumeration``: the certified stationary rkl optimum (backward
  induction inside branch and bound) against enumerating the 3x3 class;
* ``optimum_30x30_T100``: the time-indexed rkl optimum alone on a 30x30 grid at T = 100 (goal < 1 s);
* ``check``: ``fdiv check`` throughput (random MDPs per second, all claims);
* ``estimate``: the H2 estimation on the bandit (N = 10,000, R = 100) against a per-repetition loop;
* ``h3``: exact rkl/js/kl-VIM on the gridworld over 100 seeds, vectorised against a per-seed loop;
* ``certify_vs_enumeration``: certified state-action optima (branch and bound over convex occupancy
  programs) for kl, rkl, js, tv and hellinger on the 3x3 gridworld against enumerating its 65,536 policies;
* ``certify_large`` (``--large``): the same alone on FrozenLake8x8-v1 (slippery, T = 50) and a 10x10
  gridworld with obstacles (T = 30), 60 s budget each: certified or not, nodes, seconds, gap;
* ``optimize_command_30x30``: the whole ``fdiv optimize --level trajectory --time-indexed`` command on a
  30x30 grid at T = 100 (the report used to recompute the class sizes 90,001 times);
* ``engine``: per-time state distributions (T = 100) against the strongest simple baselines, a numpy loop
  that forms ``P_pi`` once and a ``scipy.sparse`` one: one policy on dense S = 100 and 1,000, 1,000 policies on
  S = 100, one policy on sparse S = 1,000 and 100,000 (10 successors); trajectory kl at T = 100; backward
  induction against mdptoolbox's ``FiniteHorizon`` where it is installed (optional); goal: ratio >= 1 on
  every row;
* ``startup``: whole-process time of ``fdiv --help`` and ``fdiv enumerate --env bandit --eps 0.28``
  against ``python -c "import numpy"`` in the same run (best of 5), and which heavy packages each loads.

Run: ``python benchmarks/run.py [--quick] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import tracemalloc
from functools import partial
from typing import Any, Callable

import numpy as np
from scipy.special import rel_entr

from tabular_fdiv import DIVERGENCES, gridworld
from tabular_fdiv.analysis.check import run_checks
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.occupancy import count_trajectories, enumerate_trajectories, state_action_distribution
from tabular_fdiv.analysis.optimize import optimize
from tabular_fdiv.trajectory import DP_DIVERGENCES, dp_divergence

from baselines import numpy_ppi_loop, scipy_ppi_loop  # benchmarks/ is the script directory, first on sys.path


def measure(fn: Callable[[], Any], repeat: int = 3, *, memory: bool = True) -> tuple[float, float, Any]:
    """(best seconds of ``repeat`` untraced runs, peak MiB of one traced run or nan, result)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    peak = float("nan")
    if memory:
        tracemalloc.start()
        fn()
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return best, peak, out


def throughputs() -> dict[str, float]:
    """Measured numpy throughput: elementwise flop/s (a * b + c), log/s, and GEMM flop/s."""
    n = 4_000_000
    a, b, c = (np.random.default_rng(i).random(n) for i in range(3))
    t_elem, _, _ = measure(lambda: a * b + c, 5)
    t_log, _, _ = measure(lambda: np.log(a), 5)
    A, B = np.random.default_rng(3).random((65536, 36)), np.random.default_rng(4).random((36, 9))
    t_gemm, _, _ = measure(lambda: A @ B, 5)
    return {"elementwise_flops": 2 * n / t_elem, "logs": n / t_log, "gemm_flops": 2 * A.size * B.shape[1] / t_gemm}


def bench_enumerate(quick: bool) -> dict[str, Any]:
    g = gridworld()
    pols = g.policies.pi
    p = state_action_distribution(g.mdp, g.expert)
    n_loop = 2000 if quick else len(pols)
    t_b, m_b, _ = measure(lambda: evaluate_class(g), 1 if quick else 3)
    t_l, m_l, _ = measure(lambda: [rel_entr(p, state_action_distribution(g.mdp, pi)).sum() for pi in pols[:n_loop]],
                          1, memory=False)
    t_l *= len(pols) / n_loop
    # roofline: occupancy (T steps of an n x S x A product and a GEMM) + about 6 elementwise
    # passes and one log per entry and divergence
    n, S, A, T = pols.shape[0], g.mdp.n_states, g.mdp.n_actions, g.mdp.horizon
    thr = throughputs()
    entries = n * S * A
    t_roof = (T * entries / thr["elementwise_flops"] + T * 2 * entries * S / thr["gemm_flops"]
              + len(DIVERGENCES) * (6 * entries / thr["elementwise_flops"] + entries / thr["logs"]))
    return {"batched_s": t_b, "peak_mib": m_b, "baseline": "per-policy API loop, kl only",
            "baseline_s": t_l, "baseline_peak_mib": m_l, "ratio": t_l / t_b,
            "roofline_s": t_roof, "time_over_roofline": t_b / t_roof, "throughputs": thr}


def bench_dp_vs_enum(quick: bool) -> dict[str, Any]:
    T = 1
    while count_trajectories(gridworld(horizon=T + 1).mdp, gridworld().expert) * 2 <= 1_000_000:
        T += 1
    T = min(T, 3) if quick else T
    g = gridworld(horizon=T)
    pl = g.policies.pi[12345]

    def dp():
        return {k: dp_divergence(g.mdp, g.expert, pl, k) for k in DP_DIVERGENCES}

    def enum():
        t = enumerate_trajectories(g.mdp, np.stack([g.expert, pl]))
        return {k: DIVERGENCES[k](t.prob[0], t.prob[1]) for k in DP_DIVERGENCES}

    t_d, m_d, vd = measure(dp)
    t_e, m_e, ve = measure(enum, 3)
    err = max(abs(vd[k] - ve[k]) / (1 + abs(ve[k])) for k in vd)
    return {"horizon": T, "trajectories": len(enumerate_trajectories(g.mdp, np.stack([g.expert, pl]))),
            "dp_s": t_d, "dp_peak_mib": m_d, "baseline": "trajectory enumeration",
            "baseline_s": t_e, "baseline_peak_mib": m_e, "ratio": t_e / t_d, "max_rel_diff": err}


def bench_dp_large() -> dict[str, Any]:
    g = gridworld(rows=10, cols=10, horizon=100)
    pl = g.policy_class.policies(g.policy_class.choices(12345))[0]
    t, m, _ = measure(lambda: {k: dp_divergence(g.mdp, g.expert, pl, k) for k in DP_DIVERGENCES})
    return {"seconds": t, "peak_mib": m, "goal_s": 0.05, "divergences": len(DP_DIVERGENCES)}


def bench_optimum_vs_enum() -> dict[str, Any]:
    g = gridworld()
    t_o, m_o, o = measure(lambda: optimize(g, "rkl"))
    t_e, m_e, r = measure(lambda: evaluate_class(g, level="trajectory", divergences="rkl"), 1, memory=False)
    return {"optimum_s": t_o, "peak_mib": m_o, "baseline": "enumerate the 65,536-policy class (trajectory rkl)",
            "baseline_s": t_e, "baseline_peak_mib": m_e, "ratio": t_e / t_o,
            "agree": bool(abs(o.value - r.values["rkl"].min()) <= 1e-12 * (1 + o.value))}


def bench_optimum_large() -> dict[str, Any]:
    g = gridworld(rows=30, cols=30, horizon=100)
    t, m, o = measure(lambda: optimize(g, "rkl", time_indexed=True))
    return {"seconds": t, "peak_mib": m, "goal_s": 1.0, "value": o.value}


def bench_check(quick: bool) -> dict[str, Any]:
    cases = 20 if quick else 200
    t, _, res = measure(lambda: run_checks(cases=cases, seed=0), 1, memory=False)
    return {"cases": cases, "seconds": t, "cases_per_s": (cases + 4) / t,
            "pairs": len(res), "failing_pairs": sum(not r.holds for r in res)}


def bench_estimate(quick: bool) -> dict[str, Any]:
    from tabular_fdiv import bandit
    from tabular_fdiv.analysis.estimation import sample_state_actions, tabular_estimate
    from tabular_fdiv.paper.h2 import h2_experiment

    b = bandit()
    N, R = (2000, 20) if quick else (10_000, 100)
    t_v, m_v, _ = measure(lambda: h2_experiment(b, samples=N, repeats=R, seed=0))

    def loop() -> None:
        rng = np.random.default_rng(0)
        for _ in range(R):
            s, a = sample_state_actions(b.mdp, b.expert, N, rng)
            pc = np.bincount(s * 3 + a, minlength=3)
            for pi in b.policies.pi:
                s2, a2 = sample_state_actions(b.mdp, pi, N, rng)
                qc = np.bincount(s2 * 3 + a2, minlength=3)
                for d in ("kl", "rkl", "js"):
                    tabular_estimate(d, pc, qc)

    t_l, _, _ = measure(loop, 1, memory=False)
    return {"samples": N, "repeats": R, "seconds": t_v, "peak_mib": m_v, "baseline": "per-repetition loop",
            "baseline_s": t_l, "ratio": t_l / t_v, "estimates_per_s": 9 * R / t_v}


def bench_h3(quick: bool) -> dict[str, Any]:
    from tabular_fdiv.paper.h3 import h3_experiment

    g = gridworld()
    seeds, iters = (10, 50) if quick else (100, 200)
    algos = ("rkl-vim", "js-vim", "kl-vim")
    t_v, m_v, a = measure(lambda: h3_experiment(g, algos=algos, seeds=seeds, iterations=iters), 1)
    t_l, _, b = measure(lambda: h3_experiment(g, algos=algos, seeds=seeds, iterations=iters, vectorise=False), 1,
                        memory=False)
    same = all(a[k]["collapsed"] == b[k]["collapsed"] for k in algos)
    return {"seeds": seeds, "iterations": iters, "seconds": t_v, "peak_mib": m_v, "baseline": "per-seed loop",
            "baseline_s": t_l, "ratio": t_l / t_v, "agree": same}


CERTIFY_DIVS = ("kl", "rkl", "js", "tv", "hellinger")


def bench_certify(quick: bool) -> dict[str, Any]:
    from tabular_fdiv.analysis.certify import certified_optimum

    g = gridworld(horizon=3 if quick else 6)
    divs = CERTIFY_DIVS[:2] if quick else CERTIFY_DIVS
    t_e, _, enum = measure(lambda: evaluate_class(g, divergences=",".join(divs)), 1, memory=False)
    rows, agree = {}, True
    t_all = 0.0
    for d in divs:
        t, _, c = measure(lambda: certified_optimum(g, d), 1, memory=False)
        t_all += t
        ok = c.certified and abs(c.value - float(enum.values[d][enum.optimal[d]])) <= 1e-9 * max(1.0, abs(c.value))
        agree &= ok
        rows[d] = {"seconds": t, "nodes": c.nodes, "gap": c.value - c.lower_bound, "certified": c.certified}
    return {"horizon": g.mdp.horizon, "divergences": rows, "seconds": t_all, "baseline": "enumeration",
            "baseline_s": t_e, "ratio": t_e / t_all, "agree": agree}


def bench_certify_large() -> dict[str, Any]:
    from tabular_fdiv import make_problem
    from tabular_fdiv.analysis.certify import certified_optimum

    problems = {"FrozenLake8x8-v1 slippery, T = 50": lambda: make_problem("FrozenLake8x8-v1", horizon=50),
                "gridworld 10x10 with obstacles, T = 30": lambda: gridworld(
                    rows=10, cols=10, horizon=30, obstacles=[(3, 3), (3, 6), (6, 3), (6, 6), (4, 4)])}
    out: dict[str, Any] = {}
    for name, make in problems.items():
        p = make()
        out[name] = {}
        for d in CERTIFY_DIVS:
            t0 = time.perf_counter()
            c = certified_optimum(p, d, time_limit=60.0)
            out[name][d] = {"seconds": time.perf_counter() - t0, "nodes": c.nodes, "certified": c.certified,
                            "value": c.value, "lower_bound": c.lower_bound, "stopped": c.stopped}
    return out


# ------------------------------------------------------------------ the exact engine against simple baselines
def bench_engine(quick: bool) -> dict[str, Any]:
    """Per-time state distributions (and trajectory KL) against the numpy and scipy.sparse P_pi loops."""
    from tabular_fdiv import random_mdp, random_sparse_mdp
    from tabular_fdiv.occupancy import choose_product, state_per_time
    from tabular_fdiv.trajectory import dp_divergence

    rng = np.random.default_rng(0)
    T = 100
    rows: dict[str, Any] = {}

    def row(name: str, mdp: Any, pis: np.ndarray, baselines: dict[str, Callable[[], Any]], repeat: int = 3) -> None:
        single = pis.shape[0] == 1
        arg = pis[0] if single else pis
        t_e, m_e, ours = measure(lambda: state_per_time(mdp, arg), repeat)
        entry: dict[str, Any] = {"engine_s": t_e, "engine_peak_mib": m_e,
                                 "product": choose_product(mdp, pis.shape[0], mdp.horizon), "baselines": {}}
        for bname, fn in baselines.items():
            t_b, m_b, theirs = measure(fn, repeat)
            diff = float(np.max(np.abs(np.asarray(theirs) - np.asarray(ours))))
            entry["baselines"][bname] = {"seconds": t_b, "peak_mib": m_b, "ratio": t_b / t_e, "max_abs_diff": diff}
        entry["best_baseline"] = min(entry["baselines"], key=lambda k: entry["baselines"][k]["seconds"])
        entry["ratio_vs_best"] = entry["baselines"][entry["best_baseline"]]["ratio"]
        rows[name] = entry

    for S in (100, 1000):
        m = random_mdp(rng, S, 4, T)
        pi = rng.dirichlet(np.ones(4), (1, S))
        loops: dict[str, Callable[[], Any]] = {
            "numpy P_pi loop": partial(numpy_ppi_loop, m.P, m.rho0, pi[0], T),
            "scipy.sparse P_pi loop": partial(scipy_ppi_loop, m.transitions, m.rho0, pi[0], T)}
        row(f"one policy, dense S = {S}", m, pi, loops)
    m = random_mdp(rng, 100, 4, T)
    n = 100 if quick else 1000
    pis = rng.dirichlet(np.ones(4), (n, 100))
    row(f"{n} policies, dense S = 100", m, pis,
        {"numpy P_pi loop": lambda: np.stack([numpy_ppi_loop(m.P, m.rho0, p, T) for p in pis])}, repeat=1)
    for S in ((1000,) if quick else (1000, 100_000)):
        m = random_sparse_mdp(rng, S, 4, T, successors=10)
        pi = rng.dirichlet(np.ones(4), (1, S))
        base: dict[str, Callable[[], Any]] = {
            "scipy.sparse P_pi loop": partial(scipy_ppi_loop, m.transitions, m.rho0, pi[0], T)}
        if S <= 1000:
            base["numpy P_pi loop"] = partial(numpy_ppi_loop, m.P, m.rho0, pi[0], T)
        row(f"one policy, sparse S = {S}, 10 successors", m, pi, base, repeat=3)
    # trajectory KL, T = 100: the chain rule over the numpy / scipy loops' state distributions
    from scipy.special import rel_entr

    m = random_sparse_mdp(rng, 1000, 4, T, successors=10)
    pe, pl = rng.dirichlet(np.ones(4), (2, 1000))
    t_e, m_e, ours = measure(lambda: dp_divergence(m, pe, pl, "kl"))

    def chain(loop: Callable[[], np.ndarray]) -> float:
        rho = loop()[:-1].mean(axis=0)
        return float(T * rho @ rel_entr(pe, pl).sum(axis=1))

    entry: dict[str, Any] = {"engine_s": t_e, "engine_peak_mib": m_e, "baselines": {}}
    for bname, loop in (("numpy P_pi loop", lambda: numpy_ppi_loop(m.P, m.rho0, pe, T)),
                        ("scipy.sparse P_pi loop", lambda: scipy_ppi_loop(m.transitions, m.rho0, pe, T))):
        t_b, m_b, theirs = measure(partial(chain, loop))
        entry["baselines"][bname] = {"seconds": t_b, "peak_mib": m_b, "ratio": t_b / t_e,
                                     "max_abs_diff": abs(theirs - ours)}
    entry["best_baseline"] = min(entry["baselines"], key=lambda k: entry["baselines"][k]["seconds"])
    entry["ratio_vs_best"] = entry["baselines"][entry["best_baseline"]]["ratio"]
    rows["trajectory kl, sparse S = 1000, T = 100 (with the support check)"] = entry
    rows |= _mdptoolbox_row(rng, T)
    return rows


def _mdptoolbox_row(rng: np.random.Generator, T: int) -> dict[str, Any]:
    """Backward induction (optimal values, T = 100) against mdptoolbox's FiniteHorizon, where installed."""
    try:
        import mdptoolbox.mdp as mtb  # optional, not a dependency (pip install pymdptoolbox)
    except Exception:
        return {"backward induction vs mdptoolbox FiniteHorizon": {"skipped": "pymdptoolbox not installed"}}
    import scipy.sparse as sparse

    from tabular_fdiv import random_sparse_mdp
    from tabular_fdiv.problems.files import load_problem, mdp_to_json
    from tabular_fdiv.analysis.optimize import rkl_backward

    S, A = 1000, 4
    m = random_sparse_mdp(rng, S, A, T, successors=10)
    expert = rng.dirichlet(np.ones(A), S)
    doc = mdp_to_json(m, {"expert": expert}) | {"expert": "expert", "class": {"kind": "deterministic",
                                                                            "noise": "none", "eps": 0.0}}
    problem = load_problem(doc)
    t_e, m_e, ours = measure(lambda: rkl_backward(problem))
    # the same induction: V_t(s) = max_a [log pi*(a|s) + sum_s' P V_{t+1}(s')] = -(the rkl cost-to-go)
    flat = sparse.csr_array(m.transitions)
    Ps = [sparse.csr_matrix(flat[np.arange(S) * A + a]) for a in range(A)]
    R = np.log(expert)

    def toolbox() -> float:
        import contextlib
        import io
        import warnings

        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():  # it prints and warns
            warnings.simplefilter("ignore")
            fh = mtb.FiniteHorizon(Ps, R, 1.0, T)
            fh.run()
        return float(-(m.rho0 @ fh.V[:, 0]))

    t_b, m_b, theirs = measure(toolbox)
    return {"backward induction, sparse S = 1000, T = 100, vs mdptoolbox FiniteHorizon": {
        "engine_s": t_e, "engine_peak_mib": m_e, "baselines": {"mdptoolbox FiniteHorizon": {
            "seconds": t_b, "peak_mib": m_b, "ratio": t_b / t_e, "max_abs_diff": abs(theirs - ours[0])}},
        "best_baseline": "mdptoolbox FiniteHorizon", "ratio_vs_best": t_b / t_e}}


def bench_optimize_command() -> dict[str, Any]:
    import subprocess
    import sys

    args = ["optimize", "--env", "gridworld", "--divergence", "rkl", "--level", "trajectory", "--rows", "30",
            "--cols", "30", "--horizon", "100", "--time-indexed", "--json"]
    code = f"import sys; sys.argv = ['fdiv'] + {args!r}\nfrom tabular_fdiv_cli.app import main\nmain()"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], capture_output=True, check=True)
    return {"seconds": time.perf_counter() - t0}


def bench_startup(quick: bool) -> dict[str, Any]:
    import subprocess
    import sys

    probe = ("import sys, runpy; sys.argv = ['fdiv'] + {args!r}\n"
             "try:\n    from tabular_fdiv_cli.app import main; main()\nexcept SystemExit:\n    pass\n"
             "heavy = [m for m in ('cvxpy', 'matplotlib', 'gymnasium', 'torch') if m in sys.modules]\n"
             "sys.stderr.write(repr(heavy))")
    runs = 2 if quick else 5

    def best(code: str) -> tuple[float, str]:
        t, err = float("inf"), ""
        for _ in range(runs):
            t0 = time.perf_counter()
            done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            t = min(t, time.perf_counter() - t0)
            err = done.stderr
        return t, err

    base, _ = best("import numpy")
    out: dict[str, Any] = {"baseline": "python -c 'import numpy'", "baseline_s": base, "runs": runs}
    for key, args in (("help", ["--help"]), ("enumerate_bandit", ["enumerate", "--env", "bandit", "--eps", "0.28"])):
        t, err = best(probe.format(args=args))
        out[key] = {"seconds": t, "over_numpy": t / base, "heavy_imports": err.strip()}
    return out


def machine() -> dict[str, Any]:
    info: dict[str, Any] = {"python": platform.python_version(), "numpy": np.__version__,
                            "cores": os.cpu_count(), "processor": platform.machine()}
    blas = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    info["blas"] = f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    return info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller loops (for the tests)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--large", action="store_true", help="also certify on FrozenLake8x8 and a 10x10 grid (minutes)")
    args = ap.parse_args()
    report = {
        "machine": machine(),
        "enumerate": bench_enumerate(args.quick),
        "dp_vs_enumeration": bench_dp_vs_enum(args.quick),
        "dp_10x10_T100": bench_dp_large(),
        "optimum_vs_enumeration": bench_optimum_vs_enum(),
        "optimum_30x30_T100": bench_optimum_large(),
        "check": bench_check(args.quick),
        "estimate": bench_estimate(args.quick),
        "h3": bench_h3(args.quick),
        "certify_vs_enumeration": bench_certify(args.quick),
        "optimize_command_30x30": bench_optimize_command(),
        "startup": bench_startup(args.quick),
        "engine": bench_engine(args.quick),
    }
    if args.large:
        report["certify_large"] = bench_certify_large()
    if args.json:
        print(json.dumps(report, indent=2))
        return
    mach = report["machine"]
    print(f"machine: {mach['cores']} cores, {mach['processor']}, Python {mach['python']}, numpy {mach['numpy']}, "
          f"BLAS {mach['blas']}")
    e = report["enumerate"]
    print(f"enumerate (65,536 policies, {len(DIVERGENCES)} divergences): {e['batched_s']:.3f} s, "
          f"{e['peak_mib']:.1f} MiB; loop (1 divergence) {e['baseline_s']:.2f} s: {e['ratio']:.1f}x; "
          f"pass-count roofline {e['roofline_s']:.3f} s (time / roofline {e['time_over_roofline']:.2f})")
    d = report["dp_vs_enumeration"]
    print(f"DP trajectory divergences at T = {d['horizon']} ({d['trajectories']} trajectories): "
          f"{d['dp_s'] * 1e3:.2f} ms "
          f"vs enumeration {d['baseline_s'] * 1e3:.1f} ms: {d['ratio']:.0f}x, peak {d['dp_peak_mib']:.2f} vs "
          f"{d['baseline_peak_mib']:.1f} MiB, max rel diff {d['max_rel_diff']:.1e}")
    d = report["dp_10x10_T100"]
    print(f"DP trajectory divergences, 10x10 grid, T = 100: {d['seconds'] * 1e3:.1f} ms for {d['divergences']} "
          f"(goal < 50 ms), peak {d['peak_mib']:.2f} MiB")
    o = report["optimum_vs_enumeration"]
    print(f"stationary rkl optimum, 3x3: {o['optimum_s'] * 1e3:.2f} ms vs enumeration {o['baseline_s']:.3f} s: "
          f"{o['ratio']:.0f}x (agree: {o['agree']})")
    o = report["optimum_30x30_T100"]
    print(f"time-indexed rkl optimum, 30x30 grid, T = 100: {o['seconds']:.3f} s (goal < 1 s), "
          f"peak {o['peak_mib']:.1f} MiB")
    c = report["check"]
    print(f"fdiv check, {c['cases']} random MDPs, every claim: {c['seconds']:.1f} s ({c['cases_per_s']:.1f} MDPs/s, "
          f"{c['pairs']} pairs, {c['failing_pairs']} failing)")
    e = report["estimate"]
    print(f"H2 estimation, bandit, kl/rkl/js, N = {e['samples']}, R = {e['repeats']}: {e['seconds'] * 1e3:.1f} ms vs "
          f"per-repetition loop {e['baseline_s']:.3f} s: {e['ratio']:.0f}x ({e['estimates_per_s']:.0f} estimates/s)")
    h = report["h3"]
    print(f"H3, gridworld, exact rkl/js/kl-VIM, {h['seeds']} seeds x {h['iterations']} iterations: "
          f"{h['seconds']:.2f} s "
          f"vs per-seed loop {h['baseline_s']:.1f} s: {h['ratio']:.0f}x (same verdicts: {h['agree']})")
    c = report["certify_vs_enumeration"]
    print(f"certified state-action optima, 3x3 gridworld T = {c['horizon']}, {', '.join(c['divergences'])}: "
          f"{c['seconds']:.2f} s vs enumeration {c['baseline_s']:.2f} s: {c['ratio']:.2f}x (agree: {c['agree']}); "
          + ", ".join(f"{k} {v['nodes']} nodes {v['seconds']:.2f} s" for k, v in c["divergences"].items()))
    print(f"fdiv optimize --level trajectory --time-indexed, 30x30 grid, T = 100, whole command: "
          f"{report['optimize_command_30x30']['seconds']:.2f} s")
    for name, rows in report.get("certify_large", {}).items():
        for k, v in rows.items():
            print(f"certify {name}, {k}: certified {v['certified']}, {v['nodes']} nodes, {v['seconds']:.1f} s, "
                  f"gap {v['value'] - v['lower_bound']:.3g}" + (f" (stopped: {v['stopped']})" if v["stopped"] else ""))
    for name, e in report["engine"].items():
        if "skipped" in e:
            print(f"engine, {name}: skipped ({e['skipped']})")
            continue
        base = "; ".join(f"{b} {v['seconds'] * 1e3:.2f} ms ({v['ratio']:.2f}x, diff {v['max_abs_diff']:.0e})"
                         for b, v in e["baselines"].items())
        prod = f", {e['product']} product" if "product" in e else ""
        print(f"engine, {name}: {e['engine_s'] * 1e3:.2f} ms{prod}, peak {e['engine_peak_mib']:.1f} MiB; {base}; "
              f"vs best: {e['ratio_vs_best']:.2f}x")
    u = report["startup"]
    for key, label in (("help", "fdiv --help"), ("enumerate_bandit", "fdiv enumerate --env bandit --eps 0.28")):
        print(f"start-up, {label}: {u[key]['seconds']:.2f} s = {u[key]['over_numpy']:.1f}x python -c 'import numpy' "
              f"({u['baseline_s']:.2f} s); heavy packages loaded: {u[key]['heavy_imports']}")


if __name__ == "__main__":
    main()
