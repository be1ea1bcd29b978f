"""Certified global optima of state-action f-divergences over a class's stationary deterministic policies.

The convex program over occupancy measures (the optimum over time-indexed
stochastic policies, and the bound of every node here) is
:mod:`tabular_fdiv.analysis.programs`.

**Certified optimum over the deterministic class** (:func:`certified_optimum`):
best-first branch and bound over the stationary deterministic policies of the class
(one option per state, control noise included).  A node pins some states; its
convex program (time-indexed and stochastic at the free states) is a lower bound on
every policy below it; a completion (the relaxed policy rounded per state to the
option nearest its time-averaged distribution, then improved by single-state
changes) evaluated exactly by the engine (:func:`tabular_fdiv.analysis.evaluate.level_distributions`
and :func:`~tabular_fdiv.analysis.evaluate.divergence_table`) is an upper bound.  The search
stops when ``upper - lower <= rtol * max(1, |upper|)``; the value it returns is
always the exact engine value of a policy of the class, the convex programs give
only the lower bound.  A search stopped by ``max_nodes`` or ``time_limit`` returns
its best policy with the proven lower bound and ``certified: False``.

The lower bound of a node is the solver's *dual* objective (Clarabel's
``obj_val_dual``, SCS's ``dobj``), less the duality gap where primal and dual
disagree: a bound by weak duality, up to the solver's feasibility tolerance, which
is set below ``rtol`` (:data:`CLARABEL_SETTINGS`).  Nodes whose value is infinite
are found from supports, without a solver (:meth:`OccupancyProgram.finite`); a node whose
program fails with every solver keeps its parent's bound (still a bound: it is a
subset) and is branched further, down to single policies, which are evaluated
exactly.  The branching state is the free state whose relaxed occupancy is furthest
from executing one option at every time (the mass-weighted L1 distance
``min_k sum_t |x_t(s, .) - n_t(s) o_k|_1``, the most relaxed mass breaking ties).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..divergences import Divergence, get_divergence
from ..errors import FdivError
from ..policy import ProductClass
from ..problems.record import Problem
from .evaluate import divergence_table, level_distributions
from .programs import (
    receive_outcome,
    MASS_TINY,
    CLARABEL_SETTINGS,
    SOLVERS,
    ProgramResult,
    check_pins,
    hull_kind,  # noqa: F401  (the hull tests import it from here)
    OccupancyProgram,
    product_class_of,
    send_outcome,
    can_fork,
    occupancy_program,
    stop_worker,
    time_indexed_occupancy,
)

__all__ = [
    "ProgramResult",
    "Certificate",
    "occupancy_program",
    "certified_optimum",
    "time_indexed_occupancy",
    "SOLVERS",
    "CLARABEL_SETTINGS",
]

@dataclass(frozen=True)
class Certificate:
    """The optimum of a state-action divergence over the stationary deterministic policies of a class.

    Attributes:
        divergence: the divergence key.
        certified: whether ``value - lower_bound <= rtol * max(1, |value|)`` was proved.
        value: the exact engine value of the best policy found (:attr:`choices`).
        lower_bound: the proven lower bound on every policy of the class.
        choices: the option picked at each state.
        policy: its executed policy ``pi[s, a]``.
        name: its name in the class.
        nodes: convex programs solved (the root included).
        evaluations: policies evaluated exactly (completions and their neighbours).
        seconds: wall time.
        ties: other policies evaluated within the tolerance of the best, as choice tuples.
        relaxed_value: the root program's value (the optimum over time-indexed
            stochastic policies of the class).
        rtol: the relative tolerance of the certificate.
        stopped: ``None``, or why the search stopped early (``max_nodes``, ``time_limit``).
    """

    divergence: str
    certified: bool
    value: float
    lower_bound: float
    choices: tuple[int, ...]
    policy: np.ndarray
    name: str
    nodes: int
    evaluations: int
    seconds: float
    ties: tuple[tuple[int, ...], ...]
    relaxed_value: float
    rtol: float
    stopped: str | None = None
    notes: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def gap(self) -> float:
        """``value - lower_bound`` (0 where both are infinite)."""
        if math.isinf(self.value) and self.value == self.lower_bound:
            return 0.0
        return self.value - self.lower_bound

    def to_dict(self) -> dict[str, Any]:
        """Plain data: every field, the policy as nested lists."""
        return {"divergence": self.divergence, "certified": self.certified, "value": self.value,
                "lower_bound": self.lower_bound, "gap": self.gap, "choices": list(self.choices),
                "policy": self.policy.tolist(), "name": self.name, "nodes": self.nodes,
                "evaluations": self.evaluations, "seconds": self.seconds,
                "ties": [list(t) for t in self.ties], "relaxed_value": self.relaxed_value,
                "rtol": self.rtol, "stopped": self.stopped}


# ------------------------------------------------------- branch and bound
#: Seconds between two reports of a search's result so far (besides one at each new incumbent).
_REPORT_EVERY = 0.05
#: The share of the time limit a worker's search gives itself (it then reports its own result; the rest
#: covers starting the worker and sending the result back before the hard deadline).
_WORKER_SHARE = 0.95
class _Evaluator:
    """Exact engine values of stationary deterministic policies, by choice vector, cached."""

    def __init__(self, problem: Problem, div: Divergence, pc: ProductClass) -> None:
        self.problem, self.div, self.pc = problem, div, pc
        self.cache: dict[tuple[int, ...], float] = {}

    def __call__(self, choices: np.ndarray) -> np.ndarray:
        """Values of choice vectors ``k[n, s]`` (evaluated once each)."""
        k = np.atleast_2d(np.asarray(choices, dtype=np.int64))
        keys = [tuple(int(c) for c in row) for row in k]
        todo = sorted({key for key in keys if key not in self.cache})
        if todo:
            pis = self.pc.policies(np.array(todo))
            p, q = level_distributions(self.problem.mdp, self.problem.expert, pis, "state_action")
            vals = divergence_table(p, q, [self.div])[self.div.key]
            self.cache.update({key: float(v) for key, v in zip(todo, vals)})
        return np.array([self.cache[key] for key in keys])


def _round(prog: OccupancyProgram, res: ProgramResult, pin: np.ndarray, expert: np.ndarray) -> np.ndarray:
    """The completion of a node: each free state's option nearest (L1) its time-averaged relaxed distribution."""
    X = res.occupancy
    mass = X.sum(axis=(0, 2))
    out = pin.copy()
    for s in np.flatnonzero(pin < 0):
        target = X[:, s].sum(axis=0) / mass[s] if mass[s] > MASS_TINY else expert[s]
        out[s] = int(np.argmin(np.abs(prog.options[s] - target[None]).sum(axis=1)))
    return out


def _improve(ev: _Evaluator, choice: np.ndarray, value: float, sizes: np.ndarray,
             rounds: int) -> tuple[np.ndarray, float]:
    """Best-improvement single-state changes from ``choice`` (exact values), at most ``rounds`` moves."""
    free = np.flatnonzero(sizes > 1)
    for _ in range(rounds):
        cands = []
        for s in free:
            for k in range(sizes[s]):
                if k != choice[s]:
                    c = choice.copy()
                    c[s] = k
                    cands.append(c)
        if not cands:
            break
        batch = np.array(cands)
        vals = ev(batch)
        j = int(np.argmin(vals))
        if not vals[j] < value:
            break
        choice, value = batch[j], float(vals[j])
    return choice, value


def _branch_state(prog: OccupancyProgram, res: ProgramResult, pin: np.ndarray) -> int:
    """The free state whose relaxed occupancy is furthest (mass-weighted L1, over time) from a single option."""
    X = res.occupancy
    n = X.sum(axis=-1)  # (T, S)
    best, best_key = -1, (-math.inf, -math.inf)
    for s in np.flatnonzero(pin < 0):
        opts = prog.options[s]  # (K, A)
        dev = np.abs(X[:, s][:, None, :] - n[:, s][:, None, None] * opts[None]).sum(axis=(0, 2))  # (K,)
        key = (float(dev.min()), float(n[:, s].sum()))
        if key > best_key:
            best, best_key = int(s), key
    return best


def _nearest(pc: ProductClass, expert: np.ndarray) -> np.ndarray:
    """Per state, the option nearest (L1) the expert's distribution: a first incumbent, found without a program."""
    return np.array([int(np.argmin(np.abs(o - expert[s][None]).sum(axis=1))) for s, o in enumerate(pc.options)])


class _Search:
    """The state of one best-first search: the incumbent, the queue of open nodes and the closed bound.

    ``report(certificate)``, where given, receives the search's result so far (a valid certificate: the
    incumbent and a proven lower bound) whenever the incumbent improves and at most every
    :data:`_REPORT_EVERY` seconds between nodes: what a stopped worker leaves (:func:`_search_in_worker`).
    """

    def __init__(self, problem: Problem, d: Divergence, rtol: float, solver: str | None, local_search: int,
                 time_limit: float | None = None, report: Callable[[Certificate], None] | None = None) -> None:
        self.start = time.perf_counter()
        self.deadline = None if time_limit is None else self.start + time_limit  # every program's solver limit
        self.d, self.rtol, self.local_search = d, rtol, local_search
        self.report, self.reported = report, -math.inf
        self.expert = problem.expert
        self.failures = 0
        self.nodes = 0
        self.floor = math.inf  # least bound among the nodes closed or pruned
        self.open_bound = -math.inf  # the bound of the node being expanded (its children not all queued yet)
        self.heap: list[tuple[float, int, np.ndarray, ProgramResult]] = []
        self.counter = 0
        self.stopped: str | None = None
        self.root: ProgramResult | None = None
        pc = product_class_of(problem)
        self.ev = _Evaluator(problem, d, pc)
        first = _nearest(pc, self.expert)  # an incumbent before the first program, whose compilation is long
        self.best_choice, self.best = first, float(self.ev(first)[0])
        self.snapshot()
        self.prog = OccupancyProgram(problem, d, solver)
        root_pin = check_pins(self.prog, None)
        self.root = self.solve(root_pin, None)
        self.open_bound = self.root.lower_bound
        choice = _round(self.prog, self.root, root_pin, self.expert)
        choice, value = _improve(self.ev, choice, float(self.ev(choice)[0]), self.prog.sizes, local_search)
        if not value > self.best:  # the root's completion, unless the first incumbent is strictly better
            self.best_choice, self.best = choice, value
        self.consider(root_pin, self.root)
        self.open_bound = math.inf
        self.snapshot()

    def snapshot(self, every: float = 0.0) -> None:
        """Send the result so far to :attr:`report` (at most every ``every`` seconds)."""
        now = time.perf_counter()
        if self.report is not None and now - self.reported >= every:
            self.reported = now
            self.report(self.certificate())

    def tol(self, v: float) -> float:
        return self.rtol * max(1.0, abs(v)) if math.isfinite(v) else 0.0

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def offer(self, choice: np.ndarray, value: float) -> None:
        """A policy of the class with its exact value: the new incumbent if it is better."""
        if value < self.best:
            self.best, self.best_choice = value, choice
            self.snapshot()

    def solve(self, pin: np.ndarray, parent: ProgramResult | None) -> ProgramResult:
        """The node's program; where every solver fails, the parent's bound (still a bound: the node is a subset)."""
        self.nodes += 1
        prog = self.prog
        try:
            return prog.solve(pin, self.deadline)
        except FdivError:
            self.failures += 1
            X = np.zeros((prog.T, prog.S, prog.A)) if parent is None else parent.occupancy
            bound = -math.inf if parent is None else parent.lower_bound
            return ProgramResult(self.d.key, math.nan, bound, math.nan, prog._policy(X, pin), X, "solver_failed", "",
                                 math.nan, "none", 0.0, tuple(int(k) for k in pin))

    def consider(self, pin: np.ndarray, res: ProgramResult) -> None:
        """Bound a node: close it, prune it, or queue it."""
        bound = res.lower_bound
        if bound == math.inf:  # every policy below is infinite
            self.floor = min(self.floor, bound)
            return
        cand = _round(self.prog, res, pin, self.expert)
        v = float(self.ev(cand)[0])
        self.offer(cand, v)
        if self.local_search:
            self.offer(*_improve(self.ev, cand, v, self.prog.sizes, self.local_search))
        if v <= bound + self.tol(v) or bound >= self.best - self.tol(self.best):
            self.floor = min(self.floor, bound)  # the completion attains the bound, or nothing below beats best
            return
        heapq.heappush(self.heap, (bound, self.counter, pin, res))
        self.counter += 1

    def expand(self, bound: float, pin: np.ndarray, res: ProgramResult, time_limit: float) -> None:
        """Branch a node on its most relaxed free state: one child per option."""
        s = _branch_state(self.prog, res, pin)
        if s < 0:  # nothing free: the node is its completion's single policy, evaluated already
            return
        self.open_bound = bound
        try:
            self._children(bound, pin, res, s, time_limit)
        finally:
            self.open_bound = math.inf

    def _children(self, bound: float, pin: np.ndarray, res: ProgramResult, s: int, time_limit: float) -> None:
        for k in range(self.prog.sizes[s]):
            if k and self.elapsed() > time_limit:
                # out of time inside an expansion: the parent goes back on the heap, its bound standing for
                # the children not yet solved (so the proven lower bound stays valid)
                heapq.heappush(self.heap, (bound, self.counter, pin, res))
                self.counter += 1
                self.stopped = "time_limit"
                return
            child = pin.copy()
            child[s] = k
            if np.all(child >= 0):  # a leaf: one policy, its exact value is the node's value
                self.offer(child, float(self.ev(child)[0]))
                continue
            self.consider(child, self.solve(child, res))

    def run(self, max_nodes: int, time_limit: float) -> None:
        """Expand the least bound until it meets the incumbent or a budget runs out."""
        while self.heap and not self.stopped:
            bound = self.heap[0][0]
            if bound >= self.best - self.tol(self.best):
                break
            if self.nodes >= max_nodes:
                self.stopped = "max_nodes"
            elif self.elapsed() > time_limit:
                self.stopped = "time_limit"
            else:
                _, _, pin, res = heapq.heappop(self.heap)
                self.expand(bound, pin, res, time_limit)
                self.snapshot(_REPORT_EVERY)

    def certificate(self) -> Certificate:
        """The search's result: the incumbent, the proven lower bound, the policies tied with it."""
        best, ev, pc = self.best, self.ev, self.ev.pc
        lower = min(best, self.floor, self.heap[0][0] if self.heap else math.inf, self.open_bound)
        certified = (math.isinf(best) and math.isinf(lower)) or best - lower <= self.tol(best)
        t = self.tol(best)
        choice = tuple(int(c) for c in self.best_choice)
        root = self.root
        ties = tuple(sorted(key for key, v in ev.cache.items() if key != choice and (v <= best + t or v == best)))
        return Certificate(self.d.key, bool(certified), best, lower, choice, pc.policies(np.array(choice))[0],
                           pc.name(np.array(choice)), self.nodes, len(ev.cache), self.elapsed(), ties,
                           math.nan if root is None else root.value, float(self.rtol),
                           None if certified else self.stopped,
                           {"root_lower_bound": -math.inf if root is None else root.lower_bound,
                            "root_duality_gap": math.nan if root is None else root.duality_gap,
                            "solver_failures": self.failures})


def certified_optimum(problem: Problem, divergence: str | Divergence, *, rtol: float = 1e-9,
                      max_nodes: int = 10_000, time_limit: float = 60.0, solver: str | None = None,
                      local_search: int = 8, worker: bool | None = None) -> Certificate:
    """The optimum of a state-action divergence over the stationary deterministic policies of the class.

    Best-first branch and bound with the convex program of :func:`occupancy_program`
    as the bound (see the module docstring; the search is :class:`_Search`).

    Args:
        problem: MDP, expert and a per-state class (the deterministic class under
            control noise, or any :class:`~tabular_fdiv.policy.ProductClass`).
        divergence: a registry name or record.
        rtol: stop when ``value - lower_bound <= rtol * max(1, |value|)``.
        max_nodes: most convex programs solved.
        time_limit: seconds, held whatever the problem: the search runs in a forked worker process
            (:func:`_search_in_worker`) that reports its best policy and proven bound as they improve and
            is stopped at the limit (a program's compilation cannot be interrupted otherwise); inside it,
            the limit is checked before each node's program and the time left is each solver call's own.
        solver: ``CLARABEL`` or ``SCS`` (default: Clarabel, SCS as the fallback).
        local_search: most single-state improvement moves from each completion (0: none).
        worker: run the search in a worker process (default: where the ``fork`` start method exists and
            this process is not itself a daemonic worker);
            ``False``: in this process, where the limit can be overrun by one program's compilation.

    Returns:
        the :class:`Certificate`; ``certified`` is False (with the best policy and
        the proven lower bound) when a budget stopped the search first.
    """
    d = get_divergence(divergence)
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and rtol >= 0):
        raise FdivError(f"rtol: must be a non-negative number, got {rtol!r}")
    if isinstance(max_nodes, bool) or not isinstance(max_nodes, (int, np.integer)) or max_nodes < 1:
        raise FdivError(f"max_nodes: must be a positive integer, got {max_nodes!r}")
    if not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise FdivError(f"time_limit: must be a positive number of seconds, got {time_limit!r}")
    product_class_of(problem)  # refused here, in one line, not in the worker
    if worker if worker is not None else can_fork():
        return _search_in_worker(problem, d, rtol, solver, local_search, int(max_nodes), float(time_limit))
    search = _Search(problem, d, rtol, solver, local_search, time_limit)
    search.run(max_nodes, time_limit)
    return search.certificate()


def _search_in_worker(problem: Problem, d: Divergence, rtol: float, solver: str | None, local_search: int,
                      max_nodes: int, time_limit: float) -> Certificate:
    """The search in a forked worker, stopped at ``time_limit`` seconds: its own result where it finishes
    (it gives itself :data:`_WORKER_SHARE` of the limit), else the last result it reported (best policy,
    proven lower bound, ``certified`` False unless already proved, ``stopped: time_limit``)."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    start = time.perf_counter()
    deadline = start + time_limit
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(send, problem, d, rtol, solver, local_search, max_nodes,
                                             _WORKER_SHARE * time_limit), daemon=True)
    proc.start()
    send.close()
    last: Certificate | None = None
    try:
        while True:
            got = receive_outcome(recv, deadline, "certify: the search's worker process")
            if got is None:
                break
            kind, payload = got
            if kind == "final":
                return replace(payload, seconds=time.perf_counter() - start)
            last = payload
    finally:
        stop_worker(proc)
        recv.close()
    if last is None:  # stopped before its first report: the expert's nearest policy, no bound
        last = _first_certificate(problem, d, rtol)
    stopped = None if last.certified else "time_limit"
    return replace(last, stopped=stopped, seconds=time.perf_counter() - start)


def _first_certificate(problem: Problem, d: Divergence, rtol: float) -> Certificate:
    """The first incumbent's certificate (:func:`_nearest`), with no proven bound."""
    pc = product_class_of(problem)
    ev = _Evaluator(problem, d, pc)
    choice = _nearest(pc, problem.expert)
    value = float(ev(choice)[0])
    key = tuple(int(c) for c in choice)
    return Certificate(d.key, False, value, -math.inf, key, pc.policies(choice)[0], pc.name(choice), 0, 1, 0.0, (),
                       math.nan, float(rtol), "time_limit", {"root_lower_bound": -math.inf,
                                                             "root_duality_gap": math.nan, "solver_failures": 0})


def _worker(conn: Any, problem: Problem, d: Divergence, rtol: float, solver: str | None, local_search: int,
            max_nodes: int, time_limit: float) -> None:
    """The search in the worker: ``("report", certificate)`` as it improves, then ``("final", certificate)``
    or ``("error", exception)``; nothing reaches the terminal."""
    def search() -> Any:
        s = _Search(problem, d, rtol, solver, local_search, time_limit, report=lambda c: conn.send(("report", c)))
        s.run(max_nodes, time_limit)
        return s.certificate()

    send_outcome(conn, search, "certify: ")
