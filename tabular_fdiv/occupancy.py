"""Exact distributions induced by policies in a :class:`~tabular_fdiv.mdp.FiniteMDP`.

Everything is batched over a leading policy axis: pass ``pi[s, a]`` for one
policy or ``pi[n, s, a]`` for n of them; a batch in gives a batch out.

Definitions (paper, section 3), with trajectories
``tau = (s_0, a_1, s_1, ..., a_T, s_T)``:

* per-time state distribution ``rho_t(s)`` for ``t = 0..T`` (``T + 1`` rows),
  ``rho_t(s') = sum_{s, a} rho_{t-1}(s) pi(a | s) P(s' | s, a)``;
* average state distribution ``rho_pi(s) = (1/T) sum_{t=1..T} rho_{t-1}(s)``
  (the states at which actions are taken, ``s_0 .. s_{T-1}``);
* average state-action distribution ``rho_pi(s, a) = rho_pi(s) pi(a | s)``;
* the trajectory distribution
  ``rho_pi(tau) = rho0(s_0) prod_t pi(a_t | s_{t-1}) P(s_t | s_{t-1}, a_t)``
  by exact enumeration of the positive-probability trajectories.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import functools
import itertools
import math
import time

import numpy as np

from .errors import FdivError
from .mdp import FiniteMDP
from .policy import as_policy_batch
from .resources import FLOAT, blas_threads, memory_limit, require, sparse_threads, thread_pool


__all__ = [
    "DEFAULT_TRAJECTORY_LIMIT",
    "PRODUCTS",
    "product_costs",
    "cost_features",
    "choose_product",
    "propagate",
    "state_per_time",
    "average_state",
    "state_distribution",
    "trusted_state_per_time",
    "trusted_state_distribution",
    "cost_to_go",
    "policy_value",
    "backward_induction",
    "option_matrix",
    "state_action_distribution",
    "Trajectories",
    "count_trajectories",
    "enumerate_trajectories",
]

#: Default cap on the number of trajectories :func:`enumerate_trajectories` builds.
DEFAULT_TRAJECTORY_LIMIT = 1_000_000
#: Cap on (policies x trajectories) probability entries held at once (8 bytes each).
MAX_PROBABILITY_ENTRIES = 50_000_000


def _batch(mdp: FiniteMDP, pi: object) -> tuple[np.ndarray, bool]:
    batched = np.ndim(pi) == 3  # type: ignore[arg-type]
    return as_policy_batch(pi, mdp.n_states, mdp.n_actions), batched


def _out(x: np.ndarray, batched: bool) -> np.ndarray:
    return x if batched else x[0]


# ------------------------------------------------------------------ the product
#: How a batch of n policies is pushed through the dynamics: ``shared`` multiplies the joint
#: ``x[n, s] pi[n, s, a]`` by the shared ``P[(s, a), s']`` every step; ``per_policy`` forms
#: ``P_pi[s, s'] = sum_a pi(a|s) P[s, a, s']`` once per policy (dense: stacked, sparse: one block-diagonal
#: matrix) and multiplies by it.  ``auto`` chooses by :func:`choose_product`.
PRODUCTS = ("auto", "shared", "per_policy")

#: Cost-model constants, seconds per unit of each feature of :func:`cost_features`, fitted by non-negative
#: least squares to timings of both paths across S = 10^2..10^5 (``python benchmarks/fit_costs.py`` measures,
#: fits and prints them; one BLAS thread, a 2-core x86 machine with OpenBLAS; the dense ones re-fitted with
#: ``--only dense --repeat 30`` on a shared machine, T = 10 and 100).  Keys: (sparse, path).
_COSTS: dict[tuple[bool, str], tuple[float, ...]] = {
    (False, "shared"): (2.43e-09, 1.46e-10, 1.03e-10, 4.63e-06),
    (False, "per_policy"): (5.15e-10, 2.44e-10, 1.14e-06),
    (True, "shared"): (0.0, 2.37e-09, 1.68e-09, 5.89e-06),
    (True, "per_policy"): (2.12e-08, 1.36e-09, 1.94e-06),
}
#: The per-policy path's matrices are built only while they take at most this share of the memory limit.
_PER_POLICY_SHARE = 0.25


def cost_features(mdp: FiniteMDP, n: int, steps: int) -> dict[str, tuple[float, ...]]:
    """The work of ``steps`` propagation steps for ``n`` policies along each path, as counts (see :data:`_COSTS`).

    Dense ``shared``: joint entries ``steps n S A``, matrix entries read
    ``steps S A S`` (every step reads ``P`` once, whatever n), matrix-matrix
    multiply-adds ``steps n S A S`` (n > 1), calls ``steps``.  Dense ``per_policy``: ``n S A S`` to form the ``P_pi``,
    ``steps n S^2`` to multiply, calls ``steps``.  Sparse (``nnz`` stored
    entries) ``shared``: ``steps n S A``, ``steps nnz`` (n = 1), ``steps n nnz``
    (n > 1), ``steps``; sparse ``per_policy``: ``n nnz`` to form each
    ``P_pi^T``, ``steps n nnz`` matrix-vector work, ``steps n`` calls.
    """
    S, A = float(mdp.n_states), float(mdp.n_actions)
    one = n == 1
    n, steps = float(n), float(steps)  # type: ignore[assignment]
    if mdp.sparse:
        nnz = float(mdp.nnz)
        return {"shared": (steps * n * S * A, steps * nnz * one, steps * n * nnz * (not one), steps),
                "per_policy": (n * nnz, steps * n * nnz, steps * n)}
    return {"shared": (steps * n * S * A, steps * S * A * S, steps * n * S * A * S * (not one), steps),
            "per_policy": (n * S * A * S, steps * n * S * S, steps)}


def product_costs(mdp: FiniteMDP, n: int, steps: int) -> dict[str, float]:
    """Estimated seconds of ``steps`` propagation steps for ``n`` policies along each path of :data:`PRODUCTS`.

    The features of :func:`cost_features` times the fitted :data:`_COSTS`.
    ``per_policy`` is ``inf`` where its matrices would not fit in a quarter of
    the memory limit.
    """
    feats = cost_features(mdp, n, steps)
    out = {path: float(sum(f * c for f, c in zip(feats[path], _COSTS[(mdp.sparse, path)]))) for path in feats}
    S2 = float(mdp.n_states) ** 2 * FLOAT  # one dense P_pi; the dense path holds a cache-sized chunk of them
    per_bytes = float(mdp.nnz) * 12.0 if mdp.sparse else S2 * min(float(n), max(1.0, _CACHE_BYTES // S2))
    if per_bytes > _PER_POLICY_SHARE * memory_limit():
        out["per_policy"] = math.inf
    return out


def choose_product(mdp: FiniteMDP, n: int, steps: int, product: str = "auto") -> str:
    """The path of :data:`PRODUCTS` to use (``auto``: the cheaper by :func:`product_costs`)."""
    if product not in PRODUCTS:
        raise FdivError(f"product: unknown product {product!r} (known: {', '.join(PRODUCTS)})")
    if product != "auto":
        return product
    costs = product_costs(mdp, n, steps)
    return "per_policy" if costs["per_policy"] < costs["shared"] else "shared"


#: The dense per-policy path runs policies in chunks whose ``P_pi`` fit in this many bytes (a core's cache),
#: all steps of a chunk before the next: a matrix read from cache every step, not from memory.
_CACHE_BYTES = 1 << 20

Visit = Callable[[slice, int, np.ndarray], "np.ndarray | None"]


def propagate(mdp: FiniteMDP, weights: np.ndarray, x0: np.ndarray, steps: int, visit: Visit, *,
              product: str = "auto", support: bool = False) -> None:
    """Run ``x_t[n, s'] = sum_{s, a} x_{t-1}[n, s] w[n, s, a] P[s, a, s']`` for ``t = 1..steps``.

    After each step ``visit(policies, t, x_t)`` sees the rows of a slice of the
    policies (it may record, rescale or clip them) and returns the rows to go on
    with, or ``None`` to end those policies' sweep early.  With ``w = pi`` the
    rows are state distributions; the trajectory recursions use other weights
    (``support=True``: the 0/1 support of ``P``).
    The product is chosen by the cost model (:func:`choose_product`): the shared
    ``P[(s, a), s']`` for the whole batch at once, or per policy ``P_pi[s, s']``
    formed once (dense: policies in cache-sized chunks, every step of a chunk
    before the next; sparse: one policy at a time, ``P_pi = D_pi P`` by a sparse
    product).  Both give the same numbers up to float rounding.

    Args:
        weights: ``w[n, s, a]``.
        x0: ``x_0[n, s]``.
        steps: how many steps.
        visit: called after every step with ``(slice of policies, t, x_t[rows, s])``.
    """
    w = np.asarray(weights, dtype=float)
    n, S, A = w.shape
    if steps < 1:
        return
    path = choose_product(mdp, n, steps, product)
    with blas_threads(0.0 if mdp.sparse else (S * A * S if path == "shared" else S * S)):
        _propagate(mdp, w, x0, steps, visit, path, support)


def _propagate(mdp: FiniteMDP, w: np.ndarray, x0: np.ndarray, steps: int, visit: Visit, path: str,
               support: bool) -> None:
    """:func:`propagate` along a chosen path (trusted inputs)."""
    n, S, A = w.shape
    if path == "shared":
        x: np.ndarray | None = np.array(x0, dtype=float)
        every = slice(0, n)
        for t in range(1, steps + 1):
            assert x is not None
            x = visit(every, t, mdp.step((x[:, :, None] * w).reshape(n, S * A), support=support))
            if x is None:
                break
        return
    if mdp.sparse:
        require("policies", float(mdp.nnz) * 40.0, "one policy's sparse transition matrix")
        for i in range(n):
            MT = mdp.policy_matrix(w[i], support=support, transposed=True)  # P_pi^T, for P_pi^T x
            x = np.array(x0[i], dtype=float)
            rows = slice(i, i + 1)
            for t in range(1, steps + 1):
                y = visit(rows, t, (MT @ x)[None])
                if y is None:
                    break
                x = y[0]
        return
    Pd = (mdp.support if support else mdp.transitions).reshape(S, A, S)
    chunk = max(1, min(n, _CACHE_BYTES // (S * S * FLOAT)))
    require("policies", float(chunk) * S * S * FLOAT, f"the per-policy transition matrices of {chunk} policies")
    for lo in range(0, n, chunk):
        rows = slice(lo, min(n, lo + chunk))
        M = np.matmul(w[rows].transpose(1, 0, 2), Pd).transpose(1, 0, 2)  # P_pi[n, s, s'], S small products
        xs: np.ndarray | None = np.array(x0[rows], dtype=float)
        M0 = M[0] if M.shape[0] == 1 else None
        for t in range(1, steps + 1):
            assert xs is not None
            xs = visit(rows, t, xs @ M0 if M0 is not None else np.matmul(xs[:, None, :], M)[:, 0])
            if xs is None:
                break


@functools.cache
def _csr_matvec() -> Callable[..., None] | None:
    """scipy's own CSR kernel, writing into a given vector (``y += A x``), or ``None`` in a scipy without it.

    Imported here, not at the top: a dense command never loads scipy.sparse (a CSR ``M`` has loaded it already).
    """
    try:
        from scipy.sparse._sparsetools import csr_matvec
    except ImportError:  # pragma: no cover - a scipy without it
        return None
    return csr_matvec


def _matvec_into(M: object, x: np.ndarray, y: np.ndarray, threads: int | None = None) -> np.ndarray:
    """``y = M x`` written into ``y`` (dense ``M``: BLAS; CSR ``M``: scipy's CSR kernel, no temporary).

    A CSR product runs in row blocks over ``threads`` threads (``None``:
    :func:`~tabular_fdiv.resources.sparse_threads`, one below
    :data:`~tabular_fdiv.resources.THREADED_MIN_NNZ` stored entries); scipy's
    kernel releases the interpreter lock, and every row's sum is the same sum in
    the same order, so the answer is bitwise the single-thread one.
    """
    if isinstance(M, np.ndarray):
        return np.dot(M, x, out=y)
    csr_matvec = _csr_matvec()
    if csr_matvec is None or M.indices.dtype != M.indptr.dtype:  # type: ignore[attr-defined]
        y[...] = M @ x
        return y
    threads = sparse_threads(M.nnz) if threads is None else threads  # type: ignore[attr-defined]
    if threads > 1 and M.shape[0] >= 2 * threads:  # type: ignore[attr-defined]
        _threaded_matvec(csr_matvec, M, x, y, threads)
        return y
    y.fill(0.0)
    csr_matvec(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x, y)  # type: ignore[attr-defined]
    return y


#: A threaded product cuts its rows into this many blocks a thread, of equal stored entries, taken in turn by
#: whichever thread is free: a thread on a core that another process holds takes fewer blocks, not a fixed half.
_BLOCKS_PER_THREAD = 4


def _threaded_matvec(csr_matvec: Callable[..., None], M: object, x: np.ndarray, y: np.ndarray,
                     threads: int) -> None:
    """``y = M x`` for a CSR ``M`` in row blocks over ``threads`` threads (this one and the pool's)."""
    indptr, indices, data = M.indptr, M.indices, M.data  # type: ignore[attr-defined]
    n_rows, n_cols = M.shape  # type: ignore[attr-defined]
    blocks = threads * _BLOCKS_PER_THREAD
    bounds = np.searchsorted(indptr, np.linspace(0, indptr[-1], blocks + 1)[1:-1]).tolist()
    bounds = [0, *bounds, n_rows]
    turn = itertools.count()

    def work() -> None:
        while (k := next(turn)) < blocks:  # next() on a count is atomic under the interpreter lock
            lo, hi = bounds[k], bounds[k + 1]
            if hi > lo:
                part = y[lo:hi]
                part.fill(0.0)
                # the row pointers of rows lo..hi index the whole indices / data arrays: views, no copy
                csr_matvec(hi - lo, n_cols, indptr[lo:hi + 1], indices, data, x, part)

    pool = thread_pool(threads - 1)
    helpers = [pool.submit(work) for _ in range(threads - 1)]
    work()
    for h in helpers:
        h.result()


class _Products:
    """``y = M x`` for one matrix ``M`` over a sequence of products, on the thread count that measures faster.

    A small product (or a one-core machine) runs on one thread.  A large one
    (:func:`~tabular_fdiv.resources.sparse_threads` > 1) times its first
    ``2 * PROBES`` products on one thread and on the machine's cores in turn, then
    runs on the cores only where their best recent time is under :data:`MARGIN`
    times one thread's (a tie keeps one thread), timing the other count again
    every :data:`RETRY` products.  On a machine whose other cores are busy the
    threads lose (a block waits for a loaded core), on an idle one they win, and
    the loop follows the load as it changes.  Every count gives bitwise the same
    answer.
    """

    #: Products timed on each count before choosing.
    PROBES = 3
    #: Every this many products the count not in use is timed again.
    RETRY = 32
    #: The cores are chosen only when their best of the last ``PROBES`` times is under this share of one thread's.
    MARGIN = 0.9

    def __init__(self, M: object) -> None:
        self.M = M
        many = 1 if isinstance(M, np.ndarray) else sparse_threads(M.nnz)  # type: ignore[attr-defined]
        self.options = (1, many) if many > 1 else (1,)
        self.recent: tuple[list[float], list[float]] = ([], [])  # the last PROBES times on each count
        self.calls = 0

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if len(self.options) == 1:
            return _matvec_into(self.M, x, y, 1)
        k = self.calls
        self.calls += 1
        if k < 2 * self.PROBES:
            i = k % 2
        else:
            threaded = min(self.recent[1]) < self.MARGIN * min(self.recent[0])
            i = int(threaded) if k % self.RETRY else int(not threaded)
        t0 = time.perf_counter()
        _matvec_into(self.M, x, y, self.options[i])
        times = self.recent[i]
        times.append(time.perf_counter() - t0)
        del times[:-self.PROBES]
        return y


def _per_time_one(mdp: FiniteMDP, pi: np.ndarray, rho: np.ndarray) -> None:
    """The per-policy loop for one policy ``pi[s, a]``, writing ``rho[t]`` in place (trusted inputs)."""
    rows = list(rho)  # row views made once, not per step
    if mdp.sparse:
        product = _Products(mdp.policy_matrix(pi, transposed=True))  # P_pi^T, for P_pi^T x
        for t in range(1, len(rows)):
            product(rows[t - 1], rows[t])
        return
    M = mdp.policy_matrix(pi)
    with blas_threads(M.size):
        for t in range(1, len(rows)):
            np.dot(rows[t - 1], M, out=rows[t])


def trusted_state_per_time(mdp: FiniteMDP, pib: np.ndarray, product: str = "auto") -> np.ndarray:
    """:func:`state_per_time` for validated ``pib[n, s, a]`` (the trusted path between kernels)."""
    n, S, A = pib.shape
    rho = np.zeros((n, mdp.horizon + 1, S))
    rho[:, 0] = mdp.rho0
    if n == 1 and choose_product(mdp, 1, mdp.horizon, product) == "per_policy":
        _per_time_one(mdp, pib[0], rho[0])
        return rho

    def record(rows: slice, t: int, x: np.ndarray) -> np.ndarray:
        rho[rows, t] = x
        return x

    propagate(mdp, pib, rho[:, 0], mdp.horizon, record, product=product)
    return rho


def state_per_time(mdp: FiniteMDP, pi: object, *, product: str = "auto") -> np.ndarray:
    """Per-time state distributions ``rho_t[n, t, s]``, shape (n, T + 1, S) (or (T + 1, S)).

    ``rho_t(s') = sum_{s, a} rho_{t-1}(s) pi(a | s) P(s' | s, a)``: either one
    product per step with the shared ``P[(s, a), s']`` or with each policy's
    ``P_pi[s, s']`` formed once (``product``, see :data:`PRODUCTS`).  The inputs
    are checked here, once; the loop runs on trusted arrays.
    """
    pib, batched = _batch(mdp, pi)
    n, S, A = pib.shape
    require("horizon" if n == 1 else "policies, horizon", float(n) * ((mdp.horizon + 1) * S + 2 * S * A) * FLOAT,
            f"the per-time state distributions of {n} policies over {mdp.horizon + 1} steps and {S} states")
    return _out(trusted_state_per_time(mdp, pib, product), batched)


def average_state(per_time: np.ndarray) -> np.ndarray:
    """``rho[..., s] = (1/T) sum_{t<T} rho_t[..., t, s]`` from per-time distributions ``[..., T + 1, S]``."""
    return per_time[..., :-1, :].mean(axis=-2)


def trusted_state_distribution(mdp: FiniteMDP, pib: np.ndarray, product: str = "auto") -> np.ndarray:
    """:func:`state_distribution` for validated ``pib[n, s, a]`` (the trusted path between kernels)."""
    n, S, _ = pib.shape
    T = mdp.horizon
    total = np.broadcast_to(mdp.rho0, (n, S)).copy()
    if n == 1 and T > 1 and choose_product(mdp, 1, T - 1, product) == "per_policy":
        x, y = mdp.rho0.copy(), np.empty(S)
        matvec = _Products(mdp.policy_matrix(pib[0], transposed=True))  # P_pi^T (dense: a transposed view)
        with blas_threads(0.0 if mdp.sparse else S * S):
            for _ in range(T - 1):
                matvec(x, y)
                total[0] += y
                x, y = y, x
        return total / T

    def accumulate(rows: slice, t: int, x: np.ndarray) -> np.ndarray:
        total[rows] += x
        return x

    propagate(mdp, pib, total.copy(), T - 1, accumulate, product=product)
    return total / T


def state_distribution(mdp: FiniteMDP, pi: object, *, product: str = "auto") -> np.ndarray:
    """Average state distribution ``rho[n, s] = (1/T) sum_{t<T} rho_t[n, s]``, shape (n, S) (or (S,)).

    Accumulated step by step: memory ``O(n S)``, not ``O(n T S)``.
    """
    pib, batched = _batch(mdp, pi)
    n, S, _ = pib.shape
    require("policies", float(n) * 4 * S * FLOAT, f"the state distributions of {n} policies over {S} states")
    return _out(trusted_state_distribution(mdp, pib, product), batched)


def state_action_distribution(mdp: FiniteMDP, pi: object, *, product: str = "auto") -> np.ndarray:
    """Average state-action distribution ``rho[n, s, a] = rho[n, s] pi[n, s, a]``, shape (n, S, A) (or (S, A))."""
    pib, batched = _batch(mdp, pi)
    n, S, _ = pib.shape
    require("policies", float(n) * 4 * S * FLOAT, f"the state distributions of {n} policies over {S} states")
    rho = trusted_state_distribution(mdp, pib, product)
    return _out(rho[:, :, None] * pib, batched)


def _values_one(mdp: FiniteMDP, pi: np.ndarray, c_pi: np.ndarray) -> np.ndarray:
    """``V[t] = c_pi[t] + P_pi V[t + 1]``, ``V[T] = 0``, for one trusted policy: ``V[t, s]``, shape (T + 1, S)."""
    T, S = c_pi.shape
    V = np.zeros((T + 1, S))
    rows = list(V)
    product = _Products(mdp.policy_matrix(pi))  # P_pi: dense (S, S) or CSR
    with blas_threads(0.0 if mdp.sparse else S * S):
        for t in range(T - 1, -1, -1):
            product(rows[t + 1], rows[t])
            rows[t] += c_pi[t]
    return V


def _cost_to_go_one(mdp: FiniteMDP, pi: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """``Q[t, s, a]`` of one trusted policy ``pi[s, a]`` for costs ``cost[t, s, a]`` (trusted inputs).

    Sparse: one loop, ``Q_t = c_t + P V_{t+1}`` straight into ``Q[t]`` (scipy's
    CSR kernel) and ``V_t = sum_a pi Q_t``: no ``P_pi`` to form.  Dense: the
    values by the ``P_pi`` loop (A times fewer entries a step), then every
    ``Q_t`` by one BLAS product ``V[1:] P^T``, shape (T, S·A), laid out as ``Q``.
    """
    T, S, A = cost.shape
    if not mdp.sparse:
        V = _values_one(mdp, pi, np.einsum("tsa,sa->ts", cost, pi))
        with blas_threads(float(T) * S * A * S):
            Q = np.dot(V[1:], mdp.transitions.T).reshape(T, S, A)
        Q += cost
        return Q
    Q = np.empty((T, S, A))
    q = Q.reshape(T, S * A)
    v = np.zeros(S)
    product = _Products(mdp.transitions)
    for t in range(T - 1, -1, -1):
        product(v, q[t])
        np.add(Q[t], cost[t], out=Q[t])
        np.einsum("sa,sa->s", pi, Q[t], out=v)
    return Q


def policy_value(mdp: FiniteMDP, pi: object, cost: np.ndarray) -> np.ndarray:
    """Expected cost-to-go of policies, ``V[n, t, s] = sum_a pi(a|s) (cost[n, t, s, a] + sum_s' P V[n, t + 1, s'])``.

    ``V[n, T] = 0``.  One policy runs the loop over ``P_pi`` (formed once, then
    one matrix-vector product per step); a batch the shared ``P[(s, a), s']``.

    Args:
        mdp: the MDP.
        pi: ``pi[n, s, a]`` (or ``pi[s, a]``).
        cost: per-step costs broadcastable to ``[n, T, S, A]``.

    Returns:
        ``V[n, t, s]``, shape (n, T + 1, S) (or (T + 1, S) for one policy).
    """
    pib, batched = _batch(mdp, pi)
    n, S, A = pib.shape
    T = mdp.horizon
    require("horizon" if n == 1 else "policies, horizon", float(n) * (T + 2) * S * (A + 1) * FLOAT,
            f"the values of {n} policies over {T} steps, {S} states and {A} actions")
    cost = np.broadcast_to(np.asarray(cost, dtype=float), (n, T, S, A))
    c_pi = np.einsum("ntsa,nsa->nts", cost, pib)
    if n == 1:
        return _out(_values_one(mdp, pib[0], c_pi[0])[None], batched)
    V = np.zeros((n, T + 1, S))
    for t in range(T - 1, -1, -1):
        V[:, t] = c_pi[:, t] + np.einsum("nsa,nsa->ns", pib, mdp.expect(V[:, t + 1]).reshape(n, S, A))
    return _out(V, batched)


def cost_to_go(mdp: FiniteMDP, pi: object, cost: np.ndarray) -> np.ndarray:
    """``Q[n, t, s, a] = cost[n, t, s, a] + sum_s' P(s'|s, a) V_{t+1}(s')`` by backward induction.

    ``V_t(s) = sum_a pi(a|s) Q_t(s, a)``, ``V_T = 0``; ``t = 0..T-1`` indexes the
    T decisions (``Q_t`` is the cost-to-go of the action taken at ``s_t``).  One
    policy: the values by :func:`policy_value`'s ``P_pi`` loop, then every
    ``Q_t`` at once by one matrix product ``P[(s, a), s'] V[s', t]``.

    Args:
        mdp: the MDP.
        pi: ``pi[n, s, a]`` (or ``pi[s, a]``).
        cost: per-step costs broadcastable to ``[n, T, S, A]``.

    Returns:
        ``Q[n, t, s, a]``, shape (n, T, S, A) (or (T, S, A) for one policy).
    """
    pib, batched = _batch(mdp, pi)
    n, S, A = pib.shape
    T = mdp.horizon
    require("horizon" if n == 1 else "policies, horizon", float(n) * (T + 2) * S * A * FLOAT,
            f"the cost-to-go of {n} policies over {T} steps, {S} states and {A} actions")
    cost = np.broadcast_to(np.asarray(cost, dtype=float), (n, T, S, A))
    if n == 1:
        return _out(_cost_to_go_one(mdp, pib[0], cost[0])[None], batched)
    Q = np.empty((n, T, S, A))
    V = np.zeros((n, S))
    for t in range(T - 1, -1, -1):
        np.add(cost[:, t], mdp.expect(V).reshape(n, S, A), out=Q[:, t])  # sum_s' P[s, a, s'] V[n, s']
        V = np.einsum("nsa,nsa->ns", pib, Q[:, t])
    return _out(Q, batched)


def option_matrix(mdp: FiniteMDP, options: np.ndarray | None) -> object:
    """``P_o[(s, k), s'] = sum_a o[s, k, a] P[s, a, s']`` for options ``o[s, k, a]`` (``None``: the actions, ``P``).

    Dense ``(S·K, S)`` for a dense MDP, CSR with 32-bit indices for a sparse one.
    """
    if options is None:
        return mdp.transitions
    S, A = mdp.n_states, mdp.n_actions
    K = options.shape[1]
    if not mdp.sparse:
        return np.einsum("ska,sat->skt", options, mdp.P).reshape(S * K, S)
    import scipy.sparse as sp

    rows = np.repeat(np.arange(S * K, dtype=np.int32), A)
    cols = (np.arange(S, dtype=np.int32)[:, None, None] * A + np.arange(A, dtype=np.int32)).repeat(K, axis=1)
    D = sp.csr_array((options.ravel(), (rows, cols.ravel())), shape=(S * K, S * A))
    out = (D @ mdp.transitions).tocsr()
    out.sort_indices()
    return sp.csr_array((out.data, out.indices.astype(np.int32), out.indptr.astype(np.int32)), shape=out.shape)


def _expect_inf(product: _Products, v: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``q = M v`` where ``v`` may hold ``+inf``: a successor with positive probability and value inf gives inf."""
    M = product.M
    top = np.isinf(v)
    product(np.where(top, 0.0, v), q)
    hit = (M @ top.astype(float)) if not isinstance(M, np.ndarray) else (M > 0) @ top
    q[np.asarray(hit) > 0] = np.inf
    return q


def backward_induction(mdp: FiniteMDP, cost: np.ndarray, *, options: np.ndarray | None = None,
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Minimal expected total cost over time-indexed choices: ``V_t(s) = min_k [c_t(s, k) + sum_s' P_k V_{t+1}]``.

    At every ``(t, s)`` one of ``K`` options is chosen; option ``k`` at ``s``
    plays actions ``o[s, k, a]`` (``options=None``: the ``A`` actions
    themselves).  The option transitions ``P_o[(s, k), s']`` are formed once;
    each step is one matrix-vector product, an add and an argmin (the first
    minimiser wins ties).  ``V_T = 0``.

    Args:
        mdp: the MDP.
        cost: ``c[t, s, k]`` or ``c[s, k]`` (the same every step), ``+inf`` where
            an option is not allowed; ``>= -inf`` is not supported (a cost, not a reward).
        options: ``o[s, k, a]``, rows on the simplex, or ``None``.

    Returns:
        ``(V[t, s], choice[t, s])``, shapes (T + 1, S) and (T, S).
    """
    S, T = mdp.n_states, mdp.horizon
    K = mdp.n_actions if options is None else int(np.shape(options)[1])
    require("horizon", float(T + 1) * S * (K + 2) * FLOAT, f"backward induction over {T} steps and {S} states")
    c = np.asarray(cost, dtype=float)
    c = np.broadcast_to(c if c.ndim == 3 else c[None], (T, S, K)).reshape(T, S * K)
    M = option_matrix(mdp, None if options is None else np.asarray(options, dtype=float))
    product = _Products(M)
    V = np.zeros((T + 1, S))
    choice = np.empty((T, S), dtype=np.int64)
    q = np.empty(S * K)
    q2 = q.reshape(S, K)
    base = np.arange(S) * K
    with blas_threads(0.0 if mdp.sparse else S * K * S):
        for t in range(T - 1, -1, -1):
            v = V[t + 1]
            if t < T - 1 and not np.isfinite(v).all():
                _expect_inf(product, v, q)
            else:
                product(v, q)
            q += c[t]
            k = q2.argmin(axis=1)
            choice[t] = k
            np.take(q, base + k, out=V[t])
    return V, choice


@dataclass(frozen=True)
class Trajectories:
    """Enumerated trajectories over the union of the supports of a policy batch.

    Attributes:
        states: ``states[m, t] = s_t``, shape (m, T + 1).
        actions: ``actions[m, t - 1] = a_t``, shape (m, T).
        prob: ``prob[n, m] = rho_{pi_n}(tau_m)``, shape (n, m); each row sums to one.
    """

    states: np.ndarray
    actions: np.ndarray
    prob: np.ndarray

    def __len__(self) -> int:
        return self.states.shape[0]


def _support_edges(mdp: FiniteMDP, pib: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edges ``(s, a, s', p)`` with positive probability under at least one policy of the batch, sorted by s."""
    s, a, t, p = mdp.edges()
    keep = pib.max(axis=0)[s, a] > 0
    return s[keep], a[keep], t[keep], p[keep]


def count_trajectories(mdp: FiniteMDP, pi: object) -> float:
    """Number of paths along edges ``(s, a, s')`` that some policy of the batch takes.

    For one policy this is exactly the number of positive-probability
    trajectories; for a batch it bounds the number positive under at least one
    policy.  Returned as a float so that counts beyond int64 still compare
    (saturating near 1e300 rather than overflowing).
    """
    pib, _ = _batch(mdp, pi)
    # E^T[s', s] = number of actions from s to s' (count @ E as E^T @ count, dense or sparse alike)
    ET = mdp.policy_matrix((pib.max(axis=0) > 0).astype(float), support=True, transposed=True)
    count = (mdp.rho0 > 0).astype(float)
    cap = 1e300 / max(1.0, float(ET.sum()))  # beyond any limit: saturate instead of overflowing to inf (and nan)
    for _ in range(mdp.horizon):
        count = ET @ np.minimum(count, cap)
    return float(np.sum(count))


def enumerate_trajectories(mdp: FiniteMDP, pi: object, *,
                           limit: int = DEFAULT_TRAJECTORY_LIMIT) -> Trajectories:
    """Every trajectory with positive probability under some policy of the batch.

    Args:
        mdp: the MDP.
        pi: ``pi[s, a]`` or ``pi[n, s, a]``.
        limit: refuse (raise) when more than this many trajectories would be built.

    Returns:
        :class:`Trajectories`; ``prob`` has a row per policy (one row for one policy).

    Raises:
        FdivError: the count (of paths along edges that some policy of the
            batch takes, an upper bound on the positive-probability ones)
            exceeds ``limit``, or the probability table would exceed
            :data:`MAX_PROBABILITY_ENTRIES`; the message names the count.
    """
    pib, _ = _batch(mdp, pi)
    n = pib.shape[0]
    count = count_trajectories(mdp, pib)
    if count > limit:
        raise FdivError(f"trajectory limit: {count:.0f} trajectories exceed the limit {limit}")
    if count * n > MAX_PROBABILITY_ENTRIES:
        raise FdivError(f"trajectory limit: {count:.0f} trajectories x {n} policies exceed "
                        f"{MAX_PROBABILITY_ENTRIES} probability entries")
    edge_s, edge_a, edge_t, edge_p = _support_edges(mdp, pib)  # sorted by s
    n_edges = np.bincount(edge_s, minlength=mdp.n_states)
    first_edge = np.concatenate(([0], np.cumsum(n_edges)[:-1]))
    edge_w = pib[:, edge_s, edge_a] * edge_p  # (n, edges)

    states = np.flatnonzero(mdp.rho0 > 0)[:, None]
    actions = np.zeros((states.shape[0], 0), dtype=int)
    prob = np.broadcast_to(mdp.rho0[states[:, 0]], (n, states.shape[0])).copy()
    for _ in range(mdp.horizon):
        last = states[:, -1]
        k = n_edges[last]
        parent = np.repeat(np.arange(states.shape[0]), k)
        offset = np.arange(parent.size) - np.repeat(np.cumsum(k) - k, k)
        e = first_edge[last][parent] + offset
        states = np.column_stack((states[parent], edge_t[e]))
        actions = np.column_stack((actions[parent], edge_a[e]))
        prob = prob[:, parent] * edge_w[:, e]
        # Edges from different policies can chain into paths no policy takes.
        keep = prob.max(axis=0) > 0
        states, actions, prob = states[keep], actions[keep], prob[:, keep]
    return Trajectories(states, actions, prob)
