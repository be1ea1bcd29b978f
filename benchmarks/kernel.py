"""The kernel at the limit (issue 26): every row as a ratio against its baseline, in one process.

Every contender of a row runs in the same process, interleaved (A B A B ...), best
of ``--repeat`` (default 5), with BLAS pinned to one thread by threadpoolctl; the
answers are asserted equal (1e-12) before any timing.  Ratio > 1: the engine is
faster.  The sparse S = 100,000 row is also compared with the memory-bandwidth
floor measured in the same run: bytes the product touches per step (values 8 B +
32-bit column 4 B per stored entry, row pointers, the vector read and written)
over the read bandwidth (a sum or dot product of 256 MiB) and the copy bandwidth
(``np.copyto``, read + written bytes counted, STREAM's convention), each measured
on one thread and on the machine's cores (the engine's large sparse products may
use them, ``resources.sparse_threads``), the lower floor taken.  Whole-process
rows (``fdiv`` start-up, the gridworld enumerate command) run the commands as
subprocesses.

Run: ``python benchmarks/kernel.py [--repeat 5] [--quick] [--rows dense,sparse,mdptoolbox,process]``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from functools import partial
from typing import Any, Callable

import numpy as np
import scipy.sparse as sp
from threadpoolctl import threadpool_info, threadpool_limits

from tabular_fdiv.mdp import FiniteMDP
from tabular_fdiv.occupancy import backward_induction, choose_product, cost_to_go, policy_value, state_per_time
from tabular_fdiv.problems.random_mdps import random_mdp, random_sparse_mdp
from tabular_fdiv.resources import (THREADED_MIN_NNZ, limited_threads, machine_cores, sparse_threads,
                                    thread_pool)

from baselines import numpy_ppi_loop, scipy_ppi_loop  # benchmarks/ is the script directory, first on sys.path

ROWS: list[tuple[str, float, str]] = []  # (work, ratio, note)
GOALS: dict[str, float] = {}  # work -> the goal for its ratio, where it is not 1.0


def goal(work: str, ratio: float) -> None:
    """Declare the goal of row ``work`` (a ratio at or above it meets it)."""
    GOALS[work] = ratio


ROUNDS: list[int] = [0]  # rounds of the last race (each row states its own)


#: Short rows go on past ``--repeat`` rounds (up to 10x as many) while the race has taken under this many
#: seconds: on a shared machine a best of 5 over a few milliseconds is often a best of 5 slowed rounds.
RACE_BUDGET_S = 2.0


def race(contenders: dict[str, Callable[[], Any]], repeat: int) -> dict[str, float]:
    """Best seconds of each contender over ``repeat`` interleaved rounds (short rows more: :data:`RACE_BUDGET_S`)."""
    best = {k: float("inf") for k in contenders}
    start, rounds = time.perf_counter(), 0
    while rounds < repeat or (rounds < 10 * repeat and time.perf_counter() - start < RACE_BUDGET_S):
        for k, fn in contenders.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
        rounds += 1
    ROUNDS[0] = rounds
    return best


def agree(a: Any, b: Any, what: str) -> None:
    diff = float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))
    assert diff <= 1e-12, f"{what}: answers differ by {diff:.2e}"


def row(work: str, t: dict[str, float], engine: str, baseline: str, note: str = "") -> None:
    ratio = t[baseline] / t[engine]
    ROWS.append((work, ratio, f"{t[engine] * 1e3:.3f} ms vs {t[baseline] * 1e3:.3f} ms {baseline}" + note
                 + f"; best of {ROUNDS[0]}"))


def dense_rows(rng: np.random.Generator, repeat: int, quick: bool) -> None:
    T = 100
    for S in (100, 1000):
        m = random_mdp(rng, S, 4, T)
        pi = rng.dirichlet(np.ones(4), S)
        agree(state_per_time(m, pi), numpy_ppi_loop(m.P, m.rho0, pi, T), f"dense S = {S}")
        t = race({"engine": lambda: state_per_time(m, pi),
                  "numpy P_pi loop": lambda: numpy_ppi_loop(m.P, m.rho0, pi, T)}, repeat * (4 if S == 100 else 1))
        extra = f"; overhead {(t['engine'] - t['numpy P_pi loop']) * 1e6:+.0f} us" if S == 100 else ""
        row(f"one policy, dense S = {S}, A = 4, T = 100, per-time distributions", t, "engine", "numpy P_pi loop",
            extra)
    n = 100 if quick else 1000
    m = random_mdp(rng, 100, 4, T)
    pis = rng.dirichlet(np.ones(4), (n, 100))
    loop = lambda: np.stack([numpy_ppi_loop(m.P, m.rho0, p, T) for p in pis])  # noqa: E731
    agree(state_per_time(m, pis), loop(), "batched")
    t = race({"engine": lambda: state_per_time(m, pis), "numpy P_pi loop per policy": loop}, max(2, repeat // 2))
    goal(f"{n} policies batched, dense S = 100", 1.5)
    row(f"{n} policies batched, dense S = 100", t, "engine", "numpy P_pi loop per policy",
        f" ({choose_product(m, n, T)} product)")


#: Each bandwidth measurement runs this many times in every round of the race it joins (it takes ~30 ms).
STREAM_SAMPLES = 3


def streams(threads: list[int]) -> tuple[dict[str, Callable[[], Any]], Callable[[dict[str, float]], dict]]:
    """Bandwidth measurements to race beside the engine, and the function that reads (copy, read) from the times.

    Copy: ``np.copyto`` of 256 MiB counted as read + written bytes (STREAM's convention).  Read: the faster of
    a sum and a dot product over one 256 MiB array (the product's matrix is read, not written, so its floor is
    a read stream).  On ``n`` > 1 threads each thread streams its own slice (numpy releases the interpreter
    lock) in the pool the sparse products use (``resources.thread_pool``).  Raced with the engine, the floor
    and the engine are timed under the same load; returns ``{n: (copy, read)}`` bytes per second.
    """
    a = np.ones(32 << 20)
    b = np.empty_like(a)
    con: dict[str, Callable[[], Any]] = {}
    for n in threads:
        cuts = np.linspace(0, a.size, n + 1).astype(int)
        parts = [(a[lo:hi], b[lo:hi]) for lo, hi in zip(cuts[:-1], cuts[1:])]
        pool = thread_pool(n) if n > 1 else None

        def each(fn: Callable[[np.ndarray, np.ndarray], Any], parts: list = parts, pool: Any = pool) -> Callable:
            if pool is None:
                return lambda: fn(a, b)
            return lambda: list(pool.map(lambda ab: fn(*ab), parts))

        for k in range(STREAM_SAMPLES):
            con[f"copy {n} {k}"] = each(lambda x, y: np.copyto(y, x))
            con[f"sum {n} {k}"] = each(lambda x, y: np.add.reduce(x))
            con[f"dot {n} {k}"] = each(lambda x, y: np.dot(x, x))

    def read(t: dict[str, float]) -> dict[int, tuple[float, float]]:
        def best(kind: str, n: int) -> float:
            return min(t[f"{kind} {n} {k}"] for k in range(STREAM_SAMPLES))
        return {n: (2 * a.nbytes / best("copy", n), a.nbytes / min(best("sum", n), best("dot", n))) for n in threads}

    return con, read


def _timed(fn: Callable[[], Any]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def banded_sparse_mdp(rng: np.random.Generator, S: int, A: int, T: int, successors: int, width: int) -> FiniteMDP:
    """A sparse MDP like :func:`random_sparse_mdp` whose successors lie within ``width`` states of ``s``
    (cyclically): the same sizes, local column indices (a grid's or a chain's kind of structure)."""
    rows = np.repeat(np.arange(S * A), successors)
    cols = (np.repeat(np.arange(S), A * successors) + rng.integers(-width, width + 1, S * A * successors)) % S
    p = rng.dirichlet(np.ones(successors), S * A).ravel()
    return FiniteMDP(sp.csr_array((p, (rows, cols)), shape=(S * A, S)), np.full(S, 1.0 / S), T, name="banded")


def floor_row(work: str, m: FiniteMDP, pi: np.ndarray, t: dict[str, float],
              bw: dict[int, tuple[float, float]]) -> None:
    """The engine's time per step against the bandwidth floor of one step ``y = P_pi^T x``.

    Bytes per step: the matrix read once (values 8 B + 32-bit column 4 B per stored entry, 32-bit row
    pointers), ``x`` read once, ``y`` written once; floor = bytes read / read bandwidth + bytes written /
    copy bandwidth, at each thread count the product may use (one, and the cores ``sparse_threads`` gives
    it), the lower taken.  The engine's time is the whole call over T steps, forming ``P_pi^T`` included.
    """
    T, S = m.horizon, m.n_states
    MT = m.policy_matrix(pi, transposed=True)
    build = min(_timed(lambda: m.policy_matrix(pi, transposed=True)) for _ in range(3))
    read, written = MT.nnz * 12 + (S + 1) * 4 + S * 8, S * 8
    floors = {n: read / bw[n][1] + written / bw[n][0] for n in sorted({1, sparse_threads(MT.nnz)}) if n in bw}
    at = min(floors, key=lambda n: floors[n])
    floor, step, one = floors[at], t["engine"] / T, t["engine, one thread"] / T
    shown = "; ".join(f"{n} thread{'s' * (n > 1)}: {floors[n] * 1e3:.2f} ms (read {bw[n][1] / 1e9:.1f} GB/s, "
                      f"copy {bw[n][0] / 1e9:.1f} GB/s)" for n in floors)
    goal(work, 1 / 1.3)
    ROWS.append((work, floor / step,
                 f"{step * 1e3:.2f} ms a step (threads chosen per product, up to {max(floors)}; on one thread "
                 f"{one * 1e3:.2f} ms; forming P_pi^T once: {build * 1e3:.1f} ms of the call) vs floor "
                 f"{floor * 1e3:.2f} ms ({(read + written) / 2**20:.1f} MiB a step; {shown}; measured in this run, "
                 f"the lower taken; ratio = floor / time, so {step / floor:.2f}x the floor); best of {ROUNDS[0]}"))


def sparse_rows(rng: np.random.Generator, repeat: int, quick: bool) -> None:
    T = 100
    stream, bandwidths = streams(sorted({1, machine_cores()})) if not quick else ({}, lambda t: {})
    cases: list[tuple[str, int, Callable[[], FiniteMDP]]] = [
        ("random successors", 1000, lambda: random_sparse_mdp(rng, 1000, 4, T, successors=10))]
    if not quick:
        cases += [("random successors", 100_000, lambda: random_sparse_mdp(rng, 100_000, 4, T, successors=10)),
                  ("successors within 64 states", 100_000,
                   lambda: banded_sparse_mdp(rng, 100_000, 4, T, successors=10, width=64))]
    for kind, S, make in cases:
        m = make()
        pi = rng.dirichlet(np.ones(4), S)
        agree(state_per_time(m, pi), scipy_ppi_loop(m.transitions, m.rho0, pi, T), f"sparse S = {S}, {kind}")
        con: dict[str, Callable[[], Any]] = {"engine": lambda: state_per_time(m, pi),
                                             "scipy.sparse P_pi loop": lambda: scipy_ppi_loop(m.transitions,
                                                                                              m.rho0, pi, T)}
        for path in ("shared", "per_policy"):
            con[path] = partial(state_per_time, m, pi, product=path)
        if S == 100_000:
            con["engine, one thread"] = partial(_one_thread, m, pi)
            con.update(stream)  # the floor timed in the same rounds as the engine, under the same load
        t = race(con, repeat)  # S = 100,000 too: best of --repeat, the floor's streams in the same rounds
        faster = min(t["shared"], t["per_policy"])
        chosen = choose_product(m, 1, T)
        row(f"one policy, sparse S = {S:,}, 10 {kind}", t, "engine", "scipy.sparse P_pi loop",
            f" ({chosen} chosen, {t[chosen] / faster:.2f}x the faster path; threads chosen per product, up to "
            f"{sparse_threads(m.nnz)}, the baseline on one)")
        if S == 100_000:
            floor_row(f"sparse S = 100,000, {kind}, against the memory-bandwidth floor (floor / time per step)",
                      m, pi, t, bandwidths(t))


def _one_thread(m: FiniteMDP, pi: np.ndarray) -> np.ndarray:
    with limited_threads(1):
        return state_per_time(m, pi)


def mdptoolbox_rows(rng: np.random.Generator, repeat: int) -> None:
    try:
        from hiive.mdptoolbox import mdp as mtb  # optional: pip install mdptoolbox-hiive
    except ImportError:
        ROWS.append(("backward induction / policy value vs mdptoolbox-hiive", float("nan"), "skipped: not installed"))
        return
    S, A, T = 1000, 4, 100
    m = random_sparse_mdp(rng, S, A, T, successors=10)
    flat = sp.csr_array(m.transitions)
    Ps = [sp.csr_matrix(flat[np.arange(S) * A + a]) for a in range(A)]
    cost = rng.random((S, A))

    def toolbox(P: Any, R: np.ndarray, check: bool) -> np.ndarray:
        with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fh = mtb.FiniteHorizon(P, R, 1.0, T, skip_check=not check)
            fh.run()
        return fh.V

    # optimal values: V_t = min_a [c + P V_{t+1}] = -max_a [-c + P (-V_{t+1})]
    agree(backward_induction(m, cost)[0].T, -toolbox(Ps, -cost, False), "backward induction")
    t = race({"engine": lambda: backward_induction(m, cost),
              "mdptoolbox skip_check=True": lambda: toolbox(Ps, -cost, False),
              "mdptoolbox with checks": lambda: toolbox(Ps, -cost, True)}, repeat)
    row("backward induction (occupancy.backward_induction), sparse S = 1,000, T = 100", t, "engine",
        "mdptoolbox skip_check=True", f"; {t['mdptoolbox with checks'] / t['engine']:.1f}x with its checks")
    pi = rng.dirichlet(np.ones(A), S)
    P_pi = [sp.csr_matrix(m.policy_matrix(pi))]
    c_pi = (pi * cost).sum(axis=1)
    agree(policy_value(m, pi, np.broadcast_to(cost, (T, S, A))).T, toolbox(P_pi, c_pi[:, None], False), "value")
    costs = np.broadcast_to(cost, (T, S, A))
    t = race({"policy_value": lambda: policy_value(m, pi, costs), "cost_to_go": lambda: cost_to_go(m, pi, costs),
              "mdptoolbox skip_check=True": lambda: toolbox(P_pi, c_pi[:, None], False)}, repeat)
    row("value of one policy (policy_value), sparse S = 1,000, T = 100", t, "policy_value",
        "mdptoolbox skip_check=True", " (its P_pi given, ours formed inside)")
    row("value of one policy (cost_to_go: every Q_t as well)", t, "cost_to_go", "mdptoolbox skip_check=True")


#: The whole-process rows run as an installed package runs: with bytecode cached (this machine sets
#: PYTHONDONTWRITEBYTECODE, under which every run recompiles the project's modules from source while numpy's
#: bytecode came with its wheel); each command runs once untimed first.
PROCESS_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def process_race(commands: dict[str, list[str]], repeat: int) -> dict[str, float]:
    """Best wall seconds of each whole-process command over ``repeat`` interleaved rounds (A B A B ...)."""
    def run(args: list[str]) -> Callable[[], Any]:
        return lambda: subprocess.run(args, capture_output=True, check=True, env=PROCESS_ENV)
    for args in commands.values():
        run(args)()  # untimed: bytecode written
    return race({k: run(v) for k, v in commands.items()}, repeat)


NAIVE = """
import numpy as np
from scipy.special import rel_entr
from tabular_fdiv import gridworld
from tabular_fdiv.occupancy import state_action_distribution
g = gridworld()
p = state_action_distribution(g.mdp, g.expert)
print(min(rel_entr(p, state_action_distribution(g.mdp, pi)).sum() for pi in g.policies.pi))
"""


def process_rows(repeat: int, quick: bool) -> None:
    py = sys.executable
    fdiv = [py, "-c", "import sys; from tabular_fdiv_cli.app import main; sys.argv[0] = 'fdiv'; main()"]
    r = max(1, repeat if not quick else 1)
    t = process_race({"numpy": [py, "-c", "import numpy"], "help": fdiv + ["--help"]}, r)
    numpy_s, help_s = t["numpy"], t["help"]
    ROWS.append(("fdiv --help vs python -c 'import numpy' (goal: at most 2x the import)", numpy_s * 2 / help_s,
                 f"{help_s:.2f} s vs {numpy_s:.2f} s import numpy ({help_s / numpy_s:.1f}x the import; "
                 f"ratio = 2 x import / help); best of {ROUNDS[0]}"))
    if quick:
        return
    enum = fdiv + ["enumerate", "--env", "gridworld", "--json"]
    report = json.loads(subprocess.run(enum, capture_output=True, check=True, text=True, env=PROCESS_ENV).stdout)
    naive_kl = float(subprocess.run([py, "-c", NAIVE], capture_output=True, check=True, text=True,
                                    env=PROCESS_ENV).stdout)
    agree(report["optimal"]["kl"]["value"], naive_kl, "gridworld KL optimum, command vs naive script")
    t = process_race({"enumerate": enum, "naive": [py, "-c", NAIVE]}, min(r, 3))
    enum_s, naive_s = t["enumerate"], t["naive"]
    goal("fdiv enumerate --env gridworld --json vs a naive per-policy script (KL only), whole processes", 5.0)
    ROWS.append(("fdiv enumerate --env gridworld --json vs a naive per-policy script (KL only), whole processes",
                 naive_s / enum_s, f"{enum_s:.2f} s vs {naive_s:.2f} s (goal 5x); best of {ROUNDS[0]}"))


def render(doc: dict[str, Any]) -> str:
    """The markdown of a recorded run: one line on the machine and the method, then the table."""
    load = doc["load_average"]
    lines = [f"One run on {doc['date']}: {doc['machine']}, {doc['cores']} cores shared with other jobs (load "
             f"average {load[0]:.1f} at the start, {load[1]:.1f} at the end), Python {doc['python']}, numpy "
             f"{doc['numpy']}, scipy {doc['scipy']}, BLAS {doc['blas']}; every contender of a row in one process, "
             f"interleaved, best of the rounds the row states (--repeat {doc['repeat']}), answers asserted equal "
             f"to 1e-12 before timing; sparse products of {doc.get('sparse_threads_min_nnz', 0):,} stored entries "
             f"or more on one thread or on {doc.get('sparse_threads', 1)} (chosen per product by timing), the "
             "bandwidth floor measured on both.  "
             "Ratio > 1: the engine is faster; a row short of its goal says so.",
             "", "| work | engine vs baseline (> 1: engine faster) | times |", "|---|---|---|"]
    for r in doc["rows"]:
        ratio, target = r["ratio"], r["goal"]
        if ratio is None:
            shown = "–"
        elif ratio >= target:
            shown = f"{ratio:.2f}x ✔"
        elif ratio < 1.0 <= target:  # slower than its baseline
            shown = f"{ratio:.2f}x **loses**"
        else:
            shown = f"{ratio:.2f}x **short of the goal ({target:.2f}x)**"
        lines.append(f"| {r['work']} | {shown} | {r['note']} |")
    return "\n".join(lines)


def summary(doc: dict[str, Any]) -> str:
    """One line for the README: how many rows of a recorded run meet their goal, and which fall short."""
    rows = [r for r in doc["rows"] if r["ratio"] is not None]
    short = [r for r in rows if r["ratio"] < r["goal"]]
    names = "; ".join(f"{r['work']}: {r['ratio']:.2f}x (goal {r['goal']:.2f}x)" for r in short)
    return (f"Kernel benchmark, one run on {doc['date']} ({doc['cores']} shared cores, BLAS {doc['blas']}): "
            f"{len(rows) - len(short)} of {len(rows)} rows meet their goal"
            + (f"; short: {names}." if short else ".")
            + " [The table](docs/benchmarks.md).")


def record(repeat: int, blas: list[str], load: tuple[float, float]) -> dict[str, Any]:
    """The run as plain data (``--json FILE`` writes it, ``--from-json FILE`` renders it)."""
    import scipy

    cpu = platform.processor() or "cpu"
    if os.path.exists("/proc/cpuinfo"):
        names = [ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    return {"date": str(datetime.date.today()), "machine": f"{platform.machine()} {cpu}",
            "cores": os.cpu_count(), "sparse_threads": machine_cores(), "sparse_threads_min_nnz": THREADED_MIN_NNZ,
            "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "blas": ", ".join(blas), "repeat": repeat, "load_average": list(load),
            "rows": [{"work": w, "ratio": None if not np.isfinite(x) else float(x), "goal": GOALS.get(w, 1.0),
                      "note": n} for w, x, n in ROWS]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="small sizes only (seconds)")
    ap.add_argument("--rows", default="dense,sparse,mdptoolbox,process",
                    help="comma-separated groups to run: dense, sparse, mdptoolbox, process (whole commands)")
    ap.add_argument("--json", metavar="FILE", help="also record the run in FILE (a new file)")
    ap.add_argument("--from-json", metavar="FILE", help="print the table of a recorded run; measure nothing")
    ap.add_argument("--summary", action="store_true", help="with --from-json: one line (the README's)")
    args = ap.parse_args()
    if args.from_json:
        with open(args.from_json) as f:
            doc = json.load(f)
        print(summary(doc) if args.summary else render(doc))
        return
    if args.json and os.path.exists(args.json):
        ap.error(f"--json: {args.json} exists (a recorded run is never replaced; remove it first)")
    groups = set(args.rows.split(","))
    if groups - {"dense", "sparse", "mdptoolbox", "process"}:
        ap.error(f"--rows: unknown group(s) {sorted(groups - {'dense', 'sparse', 'mdptoolbox', 'process'})}")
    load0 = os.getloadavg()[0]
    rng = np.random.default_rng(0)
    with threadpool_limits(1, user_api="blas"):
        blas = [f"{i['internal_api']} {i['version']} ({i['num_threads']} thread)" for i in threadpool_info()
                if i["user_api"] == "blas"]
        if "dense" in groups:
            dense_rows(rng, args.repeat, args.quick)
        if "sparse" in groups:
            sparse_rows(rng, args.repeat, args.quick)
        if "mdptoolbox" in groups:
            mdptoolbox_rows(rng, args.repeat)
    try:
        if "process" in groups:
            process_rows(args.repeat, args.quick)
    except subprocess.CalledProcessError as err:  # the command itself failed: say so, keep the other rows
        ROWS.append(("whole-process rows", float("nan"), f"skipped: {' '.join(err.cmd[3:])} exited {err.returncode}"))
    doc = record(args.repeat, blas, (load0, os.getloadavg()[0]))
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "x") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
    print(render(doc))


if __name__ == "__main__":
    main()
