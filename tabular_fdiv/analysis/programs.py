"""The convex program over occupancy measures: a state-action divergence's optimum over time-indexed policies.


**The convex program.**  A time-indexed stochastic policy ``pi_t(a|s)``, t = 0..T-1,
induces the occupancy measures ``x_t(s, a) = rho_t(s) pi_t(a|s)``.  The sequences
they form are exactly the polytope

* ``sum_a x_0(s, a) = rho0(s)``,
* ``sum_a x_{t+1}(s', a) = sum_{s, a} x_t(s, a) P(s'|s, a)``,
* ``x >= 0``,
* the class at each state, as linear constraints on ``x_t(s, .)`` against its mass
  ``n_t(s) = sum_b x_t(s, b)``: ``x_t(s, .) / n_t(s)`` lies in the convex hull of the
  state's options (the executed distributions the class may pick there).  Under
  ``uniform`` noise that hull is ``x_t(s, a) >= (eps/A) n_t(s)``; under
  ``uniform_other`` it is the box ``[eps/(A-1), 1-eps]`` (one side of it binding,
  see :func:`hull_kind` for the proof); a state with one fixed option ``m`` has
  ``x_t(s, a) = m_a n_t(s)``.  Options of any other shape are written as the hull
  itself, ``x_t(s, .) = sum_k w_t(s, k) o_k`` with ``w >= 0``.

Conversely every point of the polytope is the occupancy of the time-indexed policy
``pi_t(a|s) = x_t(s, a) / n_t(s)`` (any option where ``n_t(s) = 0``).  The learner's
average state-action distribution is ``(1/T) sum_t x_t``, linear in ``x``, and the
objective ``D_f(rho*, (1/T) sum_t x_t)`` with the expert's ``rho*`` constant is
convex in ``x`` for every f (the perspective ``q f(p/q)`` with ``p`` fixed; the
forms are :func:`tabular_fdiv.divergences.perspective_cvx`).  So the optimum over
time-indexed stochastic policies of the class is one convex program
(:func:`occupancy_program`), solved by Clarabel (SCS as the fallback).

The same program *without* time indexing is not convex: a stationary policy needs
``x_t(s, a) / n_t(s)`` to be the same for every t, i.e. ``x_t(s, a) n_u(s) =
x_u(s, a) n_t(s)``, which couples the ``x_t`` across time bilinearly.  Stationary
policies enter only through that constraint, which branch and bound imposes state by
state: a *pinned* state takes one option at every time, which is linear again.

Branch and bound over the stationary deterministic policies, with these programs
as its bounds, is :mod:`tabular_fdiv.analysis.certify`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp

from ..divergences import Divergence, get_divergence, perspective_cvx
from ..errors import FdivError
from ..occupancy import state_action_distribution
from ..policy import ProductClass
from ..problems.record import Problem

__all__ = [
    "ProgramResult",
    "occupancy_program",
    "time_indexed_occupancy",
    "SOLVERS",
    "CLARABEL_SETTINGS",
    "product_class_of",
    "send_outcome",
    "receive_outcome",
]

#: Solvers tried in order (a solver that fails or returns an inaccurate status hands over to the next).
SOLVERS = ("CLARABEL", "SCS")

#: Clarabel's settings: the default gap and feasibility tolerances (1e-8) tightened below the
#: certificate's relative tolerance (1e-9).  At these settings the duality gap is ~1e-12 (median,
#: relative) and under 1e-9 on every node we measured; tighter ones (1e-13) gain little accuracy
#: and end most solves as ``AlmostSolved`` (cvxpy's ``optimal_inaccurate``).
CLARABEL_SETTINGS: dict[str, Any] = {
    "tol_gap_abs": 1e-12,
    "tol_gap_rel": 1e-12,
    "tol_feas": 1e-10,
    "tol_ktratio": 1e-8,
    "max_iter": 400,
}
#: Clarabel's second try, where the first fails (numerical error, iteration limit).
CLARABEL_RELAXED: dict[str, Any] = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 400}
#: SCS (a first-order method: accurate to about its eps).
SCS_SETTINGS: dict[str, Any] = {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 100_000}

#: Mass below which a state counts as unreached when a policy is read off an occupancy.
MASS_TINY = 1e-14


# ---------------------------------------------------------------- results
@dataclass(frozen=True)
class ProgramResult:
    """The optimum of the convex program over time-indexed stochastic policies.

    Attributes:
        divergence: the divergence key.
        value: the program's optimal value (the solver's primal objective; ``inf``
            when the program is infeasible: every policy of the class has an
            infinite divergence).
        lower_bound: the solver's dual objective (a lower bound on the program's
            optimum, by weak duality); ``value - |duality_gap|`` where the solver
            reports no dual objective.
        exact_value: the engine's exact value of :attr:`policy`, by the forward
            recursion of :func:`time_indexed_occupancy` and the registry formula.
        policy: the optimal executed policy ``pi[t, s, a]``, t = 0..T-1; at a
            state the policy does not reach at time t, the mean of its options
            (uniform for the noise models).
        occupancy: the program's ``x[t, s, a]``.
        status: the solver's status (cvxpy's names: ``optimal``, ``infeasible``, ...).
        solver: the solver that produced the answer.
        duality_gap: primal minus dual objective where the solver reports both
            (``gap_source`` ``solver``), else ``value - exact_value`` (``exact``).
        gap_source: ``solver`` or ``exact``.
        seconds: wall time of the solve (compilation included on the first).
        pinned: the pins ``pinned[s]`` (-1 free) the program was solved with.
    """

    divergence: str
    value: float
    lower_bound: float
    exact_value: float
    policy: np.ndarray
    occupancy: np.ndarray
    status: str
    solver: str
    duality_gap: float
    gap_source: str
    seconds: float
    pinned: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: every field, arrays as nested lists."""
        return {"divergence": self.divergence, "value": self.value, "lower_bound": self.lower_bound,
                "exact_value": self.exact_value, "status": self.status, "solver": self.solver,
                "duality_gap": self.duality_gap, "gap_source": self.gap_source, "seconds": self.seconds,
                "pinned": list(self.pinned), "policy": self.policy.tolist(), "occupancy": self.occupancy.tolist()}


# ------------------------------------------------------- the class as a hull
def hull_kind(options: np.ndarray, atol: float = 1e-12) -> tuple[str, np.ndarray, np.ndarray]:
    """How the convex hull of a state's options ``o[k, a]`` is written: ``("low" | "high" | "hull", lo, hi)``.

    ``lo``, ``hi``: the entrywise minimum and maximum of the options.

    * ``low``: every option is ``lo + beta e_k`` with ``beta = 1 - sum(lo) >= 0`` and
      every action ``k`` among them.  Then ``hull = {m in simplex : m >= lo}``
      exactly.  Proof: each option satisfies it.  Conversely, for ``m >= lo``
      summing to one, ``m - lo >= 0`` sums to ``beta``, and
      ``m = sum_a ((m_a - lo_a) / beta) (lo + beta e_a)`` is a convex combination
      of the options (``beta = 0``: ``m = lo`` is the single option).  The upper
      bound ``m_a <= lo_a + beta = hi_a`` follows from the others' lower bounds.
    * ``high``: every option is ``hi - beta e_k`` with ``beta = sum(hi) - 1 > 0``,
      every action among them.  Then ``hull = {m in simplex : m <= hi}``: for such
      ``m``, ``hi - m >= 0`` sums to ``beta`` and
      ``m = sum_a ((hi_a - m_a) / beta) (hi - beta e_a)``.
    * ``hull``: anything else; the program writes ``x = sum_k w_k o_k, w >= 0``.

    The noise models: ``uniform`` at level eps gives ``(1 - eps) e_k + eps / A =
    lo + (1 - eps) e_k`` with ``lo = eps / A``: kind ``low``, i.e.
    ``x_t(s, a) >= (eps / A) n_t(s)``.  ``uniform_other`` gives
    ``(1 - eps) e_k + eps (1 - e_k) / (A - 1) = eps / (A - 1) + beta e_k`` with
    ``beta = 1 - eps A / (A - 1)``: for ``eps <= (A - 1) / A`` kind ``low``, the box
    ``eps / (A - 1) <= m_a <= 1 - eps`` of which the lower side binds; for larger
    eps (``beta < 0``) kind ``high``, the box ``1 - eps <= m_a <= eps / (A - 1)`` of
    which the upper side binds.  ``none`` is ``low`` with ``lo = 0``.  A fixed
    option ``m`` is ``low`` with ``beta = 0``: ``x_t(s, a) = m_a n_t(s)``.  The
    program imposes the binding side only (``x >= lo n`` or ``x <= hi n``).
    """
    o = np.asarray(options, dtype=float)
    K, A = o.shape
    lo, hi = o.min(axis=0), o.max(axis=0)
    if K == 1 or np.allclose(o, lo[None], atol=atol, rtol=0):  # one distinct option: beta = 0
        return "low", lo, hi
    beta = 1.0 - lo.sum()
    if beta >= -atol and np.allclose(o, lo[None] + beta * np.eye(A)[np.argmax(o - lo, axis=1)], atol=atol, rtol=0) \
            and set(np.argmax(o - lo, axis=1).tolist()) == set(range(A)):
        return "low", lo, hi
    beta = hi.sum() - 1.0
    if beta > atol and np.allclose(o, hi[None] - beta * np.eye(A)[np.argmax(hi - o, axis=1)], atol=atol, rtol=0) \
            and set(np.argmax(hi - o, axis=1).tolist()) == set(range(A)):
        return "high", lo, hi
    return "hull", lo, hi


def product_class_of(problem: Problem) -> ProductClass:
    """The problem's per-state class; refused in one line for an explicit list of policies."""
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: certified optima need a per-state (product) class, not an explicit list")
    return pc


def time_indexed_occupancy(problem: Problem, policy: np.ndarray) -> np.ndarray:
    """The occupancy ``x[t, s, a] = rho_t(s) pi_t(a|s)`` of a time-indexed policy ``pi[t, s, a]``.

    The forward recursion ``rho_0 = rho0``, ``rho_{t+1}(s') = sum_{s, a} x_t(s, a) P(s'|s, a)``,
    one einsum per step.  A stationary ``pi[s, a]`` is broadcast over time.
    """
    mdp = problem.mdp
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    pi = np.asarray(policy, dtype=float)
    if pi.shape == (S, A):
        pi = np.broadcast_to(pi, (T, S, A))
    if pi.shape != (T, S, A):
        raise FdivError(f"policy: expected shape ({T}, {S}, {A}) or ({S}, {A}), got {pi.shape}")
    x = np.empty((T, S, A))
    rho = mdp.rho0.astype(float)
    for t in range(T):
        x[t] = rho[:, None] * pi[t]
        rho = mdp.step(x[t].reshape(S * A))  # rho_{t+1}[s'] = sum_{s, a} x_t[s, a] P[s, a, s']
    return x


# ------------------------------------------------------------ the program
class OccupancyProgram:
    """The convex program of one problem and divergence, compiled once; pins are parameters.

    Every state keeps an occupancy variable ``V[t, s, .]`` inside its hull; the
    occupancy that enters the flow and the objective is ``X = FREE * V + PIN * n``,
    so a pinned state executes its option ``m`` (``x_t(s, a) = m_a n_t(s)``) with
    ``FREE = 0, PIN = m`` and a free one its ``V`` with ``FREE = 1, PIN = 0``.  Every
    node of the branch and bound re-solves the same compiled program with new
    parameter values (cvxpy's DPP), and pinning never empties the interior of the
    inequality constraints (writing a pin as ``lo = hi`` does, and leaves Clarabel
    far less accurate).
    """

    def __init__(self, problem: Problem, div: Divergence, solver: str | None = None) -> None:
        import cvxpy as cp

        self.cp = cp
        self.problem, self.div = problem, div
        mdp = problem.mdp
        S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
        self.S, self.A, self.T = S, A, T
        pc = product_class_of(problem)
        self.pc = pc
        self.options = pc.options
        self.sizes = np.array(pc.sizes)
        kinds = [hull_kind(o) for o in pc.options]
        self.kinds = tuple(k for k, _, _ in kinds)
        self.lo0 = np.stack([lo for _, lo, _ in kinds])
        self.hi0 = np.stack([hi for _, _, hi in kinds])
        if solver is not None and str(solver).upper() not in SOLVERS:
            raise FdivError(f"solver: unknown solver {solver!r} (known: {', '.join(SOLVERS)})")
        self.solvers = SOLVERS if solver is None else (str(solver).upper(),)
        self.p = state_action_distribution(mdp, problem.expert).reshape(-1)
        pos = (self.p > 0).reshape(S, A)
        self.forbid = ~pos if math.isinf(div.f_at_zero) else np.zeros((S, A), dtype=bool)  # q must be 0
        self.need = pos if math.isinf(div.f_prime_at_inf) else np.zeros((S, A), dtype=bool)  # q must be > 0

        # Every state has its own occupancy variable V[t, s, a] inside its hull (never pinned, so the
        # program keeps a strict interior); a pinned state's occupancy in the flow and the objective is
        # the parameter times its mass instead: X = FREE * V + PIN * n (PIN = the option, FREE = 0).
        V = cp.Variable((T, S * A), nonneg=True)  # V[t, s * A + a]
        n = cp.Variable((T, S))  # n[t, s] = sum_a x_t(s, a)
        E = sp.csr_matrix(sp.kron(sp.eye(S), np.ones((A, 1))))  # (S*A, S): sums the actions of a state
        spread = n @ E.T  # n[t, s] repeated over the actions of s
        self.FREE = cp.Parameter(S * A, nonneg=True)
        self.PIN = cp.Parameter(S * A, nonneg=True)
        X = cp.multiply(self.FREE, V) + cp.multiply(self.PIN, spread)
        cons = [V @ E == n, n[0] == mdp.rho0]
        if T > 1:
            flow = sp.csr_matrix(mdp.transitions) if mdp.sparse else np.asarray(mdp.transitions)
            cons.append(n[1:] == X[:-1] @ flow)  # P[(s, a), s'], sparse or dense as stored
        low = np.array([k == "low" for k in self.kinds]).repeat(A)
        high = np.array([k == "high" for k in self.kinds]).repeat(A)
        if low.any():
            cons.append(V[:, low] >= cp.multiply(self.lo0.reshape(-1)[low], spread[:, low]))
        if high.any():
            cons.append(V[:, high] <= cp.multiply(self.hi0.reshape(-1)[high], spread[:, high]))
        self.W: dict[int, Any] = {}
        for s, kind in enumerate(self.kinds):
            if kind == "hull":
                W = cp.Variable((T, pc.sizes[s]), nonneg=True)
                cons.append(V[:, s * A:(s + 1) * A] == W @ pc.options[s])
                self.W[s] = W
        y = cp.sum(X, axis=0) / T
        expr, extra = perspective_cvx(div, self.p, y)
        self.X = X
        self.program = cp.Problem(cp.Minimize(expr), cons + extra)
        # cvxpy types its compute_once decorator Callable[[T], R], which drops is_dcp's dpp parameter
        if not self.program.is_dcp(dpp=True):  # type: ignore[call-arg]  # pragma: no cover - a guard
            raise FdivError(f"certify: the program for {div.key} is not DPP")

    # -------------------------------------------------------------- pins
    def allowed(self, pin: np.ndarray) -> list[np.ndarray]:
        """Per state, the options a node allows (all of them, or the pinned one)."""
        return [o[[int(pin[s])]] if pin[s] >= 0 else o for s, o in enumerate(self.options)]

    def _set(self, pin: np.ndarray) -> None:
        free = np.ones((self.S, self.A))
        fixed = np.zeros((self.S, self.A))
        for s in np.flatnonzero(pin >= 0):
            free[s] = 0.0
            fixed[s] = self.options[s][int(pin[s])]
        self.FREE.value = free.reshape(-1)
        self.PIN.value = fixed.reshape(-1)

    # ------------------------------------------------------------- solve
    def _run(self, name: str, opts: dict[str, Any], deadline: float | None = None) -> tuple[str, float, float | None]:
        """One solver call: ``(status, primal value, dual value or None)``; the variables are set."""
        import contextlib
        import io

        # cvxpy's "solution may be inaccurate": the status says it; a solver's own prints (SCS's "MKL Pardiso:
        # ... ERROR: init_lin_sys_work failure") would land in the middle of --json on stdout
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            return self._run_quiet(name, opts, deadline)

    def _run_quiet(self, name: str, opts: dict[str, Any], deadline: float | None = None
                   ) -> tuple[str, float, float | None]:
        cp = self.cp
        prog = self.program
        data, chain, inverse = prog.get_problem_data(name, canon_backend="SCIPY", solver_opts=dict(opts))
        if deadline is not None:  # the time left after compiling is the solver's own limit
            left = deadline - time.perf_counter()
            if left <= 0:
                return "time_limit", math.inf, None
            opts = opts | ({"time_limit": left} if name == "CLARABEL" else {"time_limit_secs": left})
        raw = chain.solve_via_data(prog, data, warm_start=False, verbose=False, solver_opts=dict(opts))
        prog.unpack_results(raw, chain, inverse)
        status = prog.status
        value = prog.value
        dual = None
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            if name == "CLARABEL":
                dual = float(value) - (float(raw.obj_val) - float(raw.obj_val_dual))
            elif name == "SCS":
                info = raw["info"]
                dual = float(value) - (float(info["pobj"]) - float(info["dobj"]))
        return status, (math.inf if value is None else float(value)), dual

    def finite(self, pin: np.ndarray) -> bool:
        """Whether the node's optimum is finite, decided from supports (exactly, no solver).

        The value is infinite unless some point of the node's polytope has ``q = 0``
        wherever ``p = 0`` and ``f(0+) = inf`` (forbidden pairs) and ``q > 0`` wherever
        ``p > 0`` and ``f'(inf) = inf`` (needed pairs).  Backwards in time, a state is
        *banned* at t when none of its allowed options avoids the pairs forbidden at t
        (the forbidden ones, and at t < T-1 the actions that may lead to a state banned
        at t+1); elsewhere the mean of the options that avoid them has the largest
        support any admissible choice can have.  The policy of those means reaches the
        union of every admissible policy's supports; the node is finite iff it starts
        on no banned state and covers every needed pair.
        """
        if not self.forbid.any() and not self.need.any():
            return True
        S, A, T = self.S, self.A, self.T
        mdp = self.problem.mdp
        rho0 = mdp.rho0
        allowed = self.allowed(pin)
        m = np.zeros((T, S, A))
        banned = np.zeros((T, S), dtype=bool)
        for t in range(T - 1, -1, -1):
            # actions that may lead to a banned state: a sum of positive P(s'|s, a) over banned s' is > 0
            forb = self.forbid | ((mdp.expect(banned[t + 1].astype(float)) > 0).reshape(S, A) if t < T - 1
                                  else False)
            for s, opts in enumerate(allowed):
                ok = ~(opts[:, forb[s]] > 0).any(axis=1)
                if ok.any():
                    m[t, s] = opts[ok].mean(axis=0)
                else:
                    banned[t, s] = True
        if np.any((rho0 > 0) & banned[0]):
            return False
        reach = rho0 > 0
        support = np.zeros((S, A), dtype=bool)
        for t in range(T):
            used = reach[:, None] & (m[t] > 0)
            support |= used
            reach = mdp.step(used.reshape(S * A).astype(float)) > 0
        return not np.any(self.need & ~support)

    def solve(self, pin: np.ndarray, deadline: float | None = None) -> ProgramResult:
        """The node's program; ``deadline`` (a ``time.perf_counter()`` instant) bounds every solver call by the
        time left (each solver's own time limit), and no call starts after it."""
        cp = self.cp
        start = time.perf_counter()
        pin = np.asarray(pin, dtype=np.int64)
        if not self.finite(pin):
            return self._infinite(pin, "infinite", "support", start)
        self._set(pin)
        status, value, dual, used = "solver_error", math.nan, None, ""
        done = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
        for name in self.solvers:
            for opts in ((CLARABEL_SETTINGS, CLARABEL_RELAXED) if name == "CLARABEL" else (SCS_SETTINGS,)):
                if deadline is not None and deadline <= time.perf_counter():
                    status = "time_limit"
                    break
                try:
                    status, value, dual = self._run(name, opts, deadline)
                except (cp.error.SolverError, ValueError, ArithmeticError):  # SCS: "ScsWork allocation error!"
                    status = "solver_error"
                    continue
                used = name
                if status in done:
                    break
            if status in done:
                break
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            # infeasible is impossible here: the support analysis found a point of finite value
            raise FdivError(f"certify: the convex program for {self.div.key} failed ({status}) with every solver "
                            f"({', '.join(self.solvers)})")
        X = np.maximum(np.asarray(self.X.value, dtype=float), 0.0).reshape(self.T, self.S, self.A)
        policy = self._policy(X, pin)
        exact = self._exact(time_indexed_occupancy(self.problem, policy))
        if dual is None:
            gap, source = value - exact, "exact"
            lower = value - 2.0 * abs(gap)
        else:
            # the dual objective bounds the optimum by weak duality (its point is dual feasible to the
            # solver's tolerance); where primal and dual disagree, by their difference as well
            gap, source = value - dual, "solver"
            lower = min(dual, value) - abs(gap)
        return ProgramResult(self.div.key, value, lower, exact, policy, X, str(status), used, gap, source,
                             time.perf_counter() - start, tuple(int(k) for k in pin))

    def _infinite(self, pin: np.ndarray, status: str, used: str, start: float) -> ProgramResult:
        """A node on which every policy has an infinite divergence (the mean options as its policy)."""
        policy = self._policy(np.zeros((self.T, self.S, self.A)), pin)
        x = time_indexed_occupancy(self.problem, policy)
        return ProgramResult(self.div.key, math.inf, math.inf, self._exact(x), policy, x, status, used,
                             0.0, "support", time.perf_counter() - start, tuple(int(k) for k in pin))

    def _exact(self, x: np.ndarray) -> float:
        return float(self.div(self.p, x.mean(axis=0).reshape(-1)))

    def _policy(self, X: np.ndarray, pin: np.ndarray) -> np.ndarray:
        """``pi_t(a|s) = x_t(s, a) / n_t(s)`` inside the node's hull; the mean option where unreached."""
        allowed = self.allowed(pin)
        n = X.sum(axis=-1)
        pi = np.empty_like(X)
        for s, opts in enumerate(allowed):
            mean = opts.mean(axis=0)
            for t in range(self.T):
                if n[t, s] <= MASS_TINY:
                    pi[t, s] = mean
                elif opts.shape[0] == 1:
                    pi[t, s] = opts[0]
                elif s in self.W:
                    w = np.maximum(np.asarray(self.W[s].value, dtype=float)[t], 0.0)
                    pi[t, s] = w @ opts / w.sum() if w.sum() > 0 else mean
                else:
                    pi[t, s] = _into_box(X[t, s] / n[t, s], self.lo0[s], self.hi0[s])
        return pi


def _into_box(m: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``m`` moved into ``{lo <= m <= hi, sum m = 1}`` (solver round-off only: a few ulps of change)."""
    m = np.clip(m, lo, hi)
    total = m.sum()
    if total < 1.0:
        room = hi - m
        m = m + room * ((1.0 - total) / room.sum()) if room.sum() > 0 else m
    elif total > 1.0:
        room = m - lo
        m = m - room * ((total - 1.0) / room.sum()) if room.sum() > 0 else m
    return m


def occupancy_program(problem: Problem, divergence: str | Divergence, *, pinned: np.ndarray | None = None,
                      solver: str | None = None, time_limit: float | None = None) -> ProgramResult:
    """The optimum of the state-action divergence over the time-indexed stochastic policies of the class.

    Args:
        problem: MDP, expert and a per-state class (:class:`~tabular_fdiv.policy.ProductClass`).
        divergence: a registry name or record (every row has a DCP form).
        pinned: ``pinned[s] = k`` holds state s at option k at every time (-1: free);
            default every state free.
        solver: ``CLARABEL`` or ``SCS``; default Clarabel, SCS where Clarabel fails.
        time_limit: seconds, held whatever the problem: the program is built, compiled and solved in a forked
            worker process stopped at the limit (where ``fork`` exists), the solver's own limit set to the
            time left.  Out of time, the result is the policy of the options' means with its exact value
            (as ``value`` too: a feasible point), no bound (``lower_bound = -inf``, ``duality_gap = inf``) and
            status ``time_limit``.

    Returns:
        the :class:`ProgramResult`: value, dual bound, the optimal ``pi[t, s, a]``,
        its exact value, status, duality gap and seconds.
    """
    d = get_divergence(divergence)
    if time_limit is None:
        prog = OccupancyProgram(problem, d, solver)
        return prog.solve(check_pins(prog, pinned))
    if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) or not time_limit > 0:
        raise FdivError(f"time_limit: must be a positive number of seconds (got {time_limit!r})")
    start = time.perf_counter()
    pins = _pins(np.array(product_class_of(problem).sizes), pinned)  # refused here, not in the worker
    deadline = start + 0.95 * float(time_limit)

    def work() -> ProgramResult:
        prog = OccupancyProgram(problem, d, solver)
        try:
            return prog.solve(pins, deadline)
        except FdivError:
            if time.perf_counter() < deadline:
                raise
            return _stopped_result(problem, d, pins, start)

    done, result = forked_call(work, float(time_limit)) if can_fork() else (True, work())
    return result if done else _stopped_result(problem, d, pins, start)


def _stopped_result(problem: Problem, d: Divergence, pins: np.ndarray, start: float) -> ProgramResult:
    """A program stopped by its time limit: the policy of each state's (pinned or) mean option, its exact
    value, no bound."""
    pc = product_class_of(problem)
    T = problem.mdp.horizon
    pi = np.stack([o[int(pins[s])] if pins[s] >= 0 else o.mean(axis=0) for s, o in enumerate(pc.options)])
    policy = np.broadcast_to(pi, (T,) + pi.shape).copy()
    x = time_indexed_occupancy(problem, policy)
    p = state_action_distribution(problem.mdp, problem.expert).reshape(-1)
    exact = float(d(p, x.mean(axis=0).reshape(-1)))
    # its occupancy is a feasible point of the program: the primal value there is the exact value
    return ProgramResult(d.key, exact, -math.inf, exact, policy, x, "time_limit", "", math.inf, "none",
                         time.perf_counter() - start, tuple(int(k) for k in pins))


def can_fork() -> bool:
    """Whether work can run in a forked worker: the ``fork`` start method exists and this process is not a
    daemonic worker itself (which may not start one)."""
    import multiprocessing

    return "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon


def send_outcome(conn: Any, fn: Callable[[], Any], prefix: str = "") -> None:
    """In a worker: ``("final", fn())`` through ``conn``, or ``("error", FdivError)`` where ``fn`` raised (any
    other exception wrapped, named by ``prefix``), then close it; a traceback never reaches the terminal."""
    try:
        conn.send(("final", fn()))
    except BaseException as e:  # noqa: BLE001 - raised in the parent (a traceback here would reach stderr)
        try:
            conn.send(("error", e if isinstance(e, FdivError) else FdivError(f"{prefix}{type(e).__name__}: {e}")))
        except Exception:  # pragma: no cover - the pipe is gone: the parent is stopping this worker
            pass
    finally:
        conn.close()


def forked_call(fn: Any, time_limit: float) -> tuple[bool, Any]:
    """``fn()`` in a forked worker process stopped after ``time_limit`` seconds: ``(True, its value)``, or
    ``(False, None)`` out of time; an :class:`FdivError` it raises is raised here (any other exception as an
    :class:`FdivError` naming it); nothing it would print reaches the terminal."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    deadline = time.perf_counter() + time_limit
    recv, send = ctx.Pipe(duplex=False)

    proc = ctx.Process(target=send_outcome, args=(send, fn), daemon=True)
    proc.start()
    send.close()
    try:
        got = receive_outcome(recv, deadline, "the worker process")
        return (False, None) if got is None else (True, got[1])
    finally:
        stop_worker(proc)
        recv.close()


def receive_outcome(recv: Any, deadline: float, who: str) -> tuple[str, Any] | None:
    """The next ``(kind, payload)`` a worker sent through :func:`send_outcome`, or ``None`` when ``deadline``
    (a ``time.perf_counter()`` value) passes first; an ``error`` it sent is raised here, and a worker that
    ended without a message raises :class:`FdivError` naming ``who``."""
    left = deadline - time.perf_counter()
    if left <= 0 or not recv.poll(left):
        return None
    try:
        kind, payload = recv.recv()
    except EOFError:  # the worker ended without a result (killed from outside)
        raise FdivError(f"{who} ended without a result") from None
    if kind == "error":
        raise payload
    return kind, payload


def stop_worker(proc: Any) -> None:
    """End a worker process: terminate, then kill if it does not go within a moment; reap it."""
    if proc.is_alive():
        proc.terminate()
        proc.join(0.5)
        if proc.is_alive():  # pragma: no cover - SIGTERM ignored inside a solver
            proc.kill()
    proc.join()


def check_pins(prog: OccupancyProgram, pinned: np.ndarray | None) -> np.ndarray:
    """The node's pins ``pin[s]`` (-1 free; a state with one option pinned to it), checked."""
    return _pins(prog.sizes, pinned)


def _pins(sizes: np.ndarray, pinned: np.ndarray | None) -> np.ndarray:
    S = sizes.size
    if pinned is None:
        return np.where(sizes == 1, 0, -1).astype(np.int64)
    pin = np.asarray(pinned)
    if pin.shape != (S,) or not np.issubdtype(pin.dtype, np.integer):
        raise FdivError(f"pinned: expected {S} option indices (-1: free), got {np.asarray(pinned).tolist()!r}"[:200])
    if np.any(pin < -1) or np.any(pin >= sizes):
        raise FdivError(f"pinned: option indices must lie in -1 .. sizes - 1 {list(sizes - 1)}, "
                        f"got {pin.tolist()}")
    return np.where((pin < 0) & (sizes == 1), 0, pin).astype(np.int64)
