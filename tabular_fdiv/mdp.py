"""Finite-horizon MDPs without reward: ``<S, A, P, rho0, T>`` (paper, section 3).

Transitions are stored either dense, ``P[s, a, s']`` of shape (S, A, S), or
sparse, a :class:`scipy.sparse.csr_array` ``P[(s, a), s']`` of shape (S·A, S)
(row ``s * A + a``).  Both present the same operator
:attr:`FiniteMDP.transitions` ``P[(s, a), s']``; the exact kernels
(:mod:`~tabular_fdiv.occupancy`, :mod:`~tabular_fdiv.trajectory`,
:mod:`~tabular_fdiv.analysis.optimize`, :mod:`~tabular_fdiv.analysis.certify`) only ever multiply
by it (:meth:`FiniteMDP.step`, :meth:`FiniteMDP.expect`,
:meth:`FiniteMDP.policy_matrix`) and never densify a sparse MDP.  The dense
view :attr:`FiniteMDP.P` exists for small problems and refuses (one line) when
it would not fit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from .inputs import distinct, fail, integer, label, shown
from .resources import FLOAT, require
from .sampling import categorical

if TYPE_CHECKING:  # scipy.sparse loads where a sparse matrix is built or met (about 0.1 s of every command)
    import scipy.sparse as sp

__all__ = ["FiniteMDP", "PROB_ATOL", "check_distribution", "SPARSE_DENSITY"]

#: Absolute tolerance for "sums to one" on every probability vector.
PROB_ATOL = 1e-9
#: Factories build sparse transitions when at most this share of the (S·A) x S entries is non-zero and the
#: dense array would hold more than :data:`SPARSE_MIN_ENTRIES` entries (below that dense BLAS is faster).
SPARSE_DENSITY = 0.1
SPARSE_MIN_ENTRIES = 1 << 18


def _issparse(x: object) -> bool:
    """``scipy.sparse.issparse(x)`` without importing scipy: no object is a sparse matrix before scipy.sparse loads."""
    module = sys.modules.get("scipy.sparse")
    return module is not None and bool(module.issparse(x))




def check_distribution(x: object, field_name: str, shape: tuple[int, ...] | None = None,
                       *, axis: int | tuple[int, ...] = -1) -> np.ndarray:
    """Validate an array of probability vectors and return it as float64.

    Args:
        x: array-like; nested lists are accepted.
        field_name: the name used in error messages.
        shape: the required shape, or ``None`` to accept any.
        axis: the axis (or axes) that must sum to one.

    Raises:
        FdivError: ragged or mis-shaped input, non-numbers, NaN or infinite,
            negative entries, or sums off one by more than :data:`PROB_ATOL`.
    """
    arr = _as_array(x, field_name)
    if shape is not None and arr.shape != tuple(shape):
        raise fail(field_name, f"must have shape {tuple(shape)}", got=f"shape {arr.shape}")
    if arr.size == 0:
        raise fail(field_name, "must not be empty", got=f"shape {arr.shape}")
    # fast path, two reductions: NaN fails both comparisons, +inf makes a sum off one
    if arr.min() >= 0 and np.abs(arr.sum(axis=axis) - 1.0).max() <= PROB_ATOL:
        return arr
    _explain(arr, field_name, axis)
    return arr


def _explain(arr: np.ndarray, field_name: str, axis: int | tuple[int, ...]) -> None:
    """Raise the one-line error for the first bad entry of ``arr`` (the slow path of :func:`check_distribution`)."""
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise fail(f"{field_name}{list(idx)}", "must be finite", float(arr[idx]))
    if (arr < 0).any():
        idx = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise fail(f"{field_name}{list(idx)}", "must be non-negative", float(arr[idx]))
    sums = arr.sum(axis=axis)
    off = np.abs(np.asarray(sums) - 1.0) > PROB_ATOL
    if np.any(off):
        idx = tuple(int(i) for i in np.argwhere(np.atleast_1d(off))[0])
        total = np.atleast_1d(sums)[idx]
        where = f"{list(idx)}" if np.ndim(sums) else ""
        raise fail(f"{field_name}{where}", f"must sum to 1 within {PROB_ATOL:g}", float(total))
    # unreachable: the fast path failed for a reason
    raise fail(field_name, "must be probability vectors", got=f"shape {arr.shape}")


@dataclass(frozen=True, init=False, eq=False)
class FiniteMDP:
    """A finite MDP with horizon ``T``, validated on construction.

    ``FiniteMDP(P, rho0, horizon, states=(), actions=(), name="mdp")`` with ``P``
    either dense ``P[s, a, s'] = P(s' | s, a)`` (array-like, shape (S, A, S)) or
    a ``scipy.sparse`` matrix ``P[(s, a), s']`` of shape (S·A, S), row
    ``s * A + a`` (then ``actions`` or the shape fixes A: S = number of columns).
    A sparse input stays sparse (duplicates summed, explicit zeros dropped), a
    dense one stays dense; a read-only float64 input is stored without a copy.

    Attributes:
        transitions: ``P[(s, a), s']``, shape (S·A, S): a read-only view of the
            dense array, or a read-only CSR array.
        rho0: initial state distribution ``rho0[s]``, shape (S,).
        horizon: ``T >= 1``, the number of actions in a trajectory
            ``tau = (s_0, a_1, s_1, ..., a_T, s_T)``.
        states: state labels, length S (default ``"0"``, ``"1"``, ...).
        actions: action labels, length A (default ``"0"``, ``"1"``, ...).
        name: a short name for tables.
    """

    transitions: Any
    rho0: np.ndarray
    horizon: int
    states: tuple[str, ...] = field(default=())
    actions: tuple[str, ...] = field(default=())
    name: str = "mdp"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __init__(self, P: object, rho0: object, horizon: int, states: object = (), actions: object = (),
                 name: str = "mdp") -> None:
        sparse = _issparse(P)
        if sparse:
            flat, S, A = _sparse_transitions(P, actions)
        else:
            flat, S, A = _dense_transitions(P)
        rho0 = check_distribution(rho0, "initial", shape=(S,)).copy()
        given: object = horizon
        if isinstance(given, float) and given.is_integer():  # 3.0 is the integer 3
            given = int(given)
        horizon = integer("horizon", given, 1)
        rho0.setflags(write=False)
        object.__setattr__(self, "transitions", flat)
        object.__setattr__(self, "rho0", rho0)
        object.__setattr__(self, "horizon", int(horizon))
        object.__setattr__(self, "states", _labels(states, S, "states"))
        object.__setattr__(self, "actions", _labels(actions, A, "actions"))
        object.__setattr__(self, "name", str(name))
        object.__setattr__(self, "_cache", {})
        object.__setattr__(self, "_sizes", (S, A))
        object.__setattr__(self, "_sparse", sparse)

    # ------------------------------------------------------------------ sizes
    @property
    def n_states(self) -> int:
        """S, the number of states."""
        return self._sizes[0]  # type: ignore[attr-defined]

    @property
    def n_actions(self) -> int:
        """A, the number of actions."""
        return self._sizes[1]  # type: ignore[attr-defined]

    @property
    def sparse(self) -> bool:
        """Whether the transitions are stored sparse (CSR)."""
        return self._sparse  # type: ignore[attr-defined]

    @property
    def nnz(self) -> int:
        """Stored non-zero transition entries (dense: the positive entries, counted once)."""
        if "nnz" not in self._cache:
            t = self.transitions
            self._cache["nnz"] = int(t.nnz) if self.sparse else int(np.count_nonzero(t))
        return self._cache["nnz"]

    # ------------------------------------------------------------------ views
    @property
    def P(self) -> np.ndarray:
        """Dense ``P[s, a, s']``, shape (S, A, S), read-only.

        A view for a dense MDP; for a sparse one a dense copy (cached), refused
        when it would not fit (the kernels never ask for it).
        """
        S, A = self._sizes  # type: ignore[attr-defined]
        if not self.sparse:
            return self.transitions.reshape(S, A, S)
        if "dense" not in self._cache:
            require("transitions", float(S) * A * S * FLOAT, f"a dense copy of the {S} x {A} x {S} transitions")
            dense = self.transitions.toarray().reshape(S, A, S)
            dense.setflags(write=False)
            self._cache["dense"] = dense
        return self._cache["dense"]

    @property
    def support(self) -> Any:
        """``1[P(s'|s, a) > 0]`` as float64 ``[(s, a), s']``, in the storage format of :attr:`transitions`."""
        if "support" not in self._cache:
            t = self.transitions
            if self.sparse:
                import scipy.sparse as sp

                sup = sp.csr_array((np.ones_like(t.data), t.indices, t.indptr), shape=t.shape, copy=False)
            else:
                sup = (t > 0).astype(float)
            self._cache["support"] = sup
        return self._cache["support"]

    def _transposed(self, support: bool = False) -> Any:
        """``P[(s, a), s']`` transposed as CSR, 32-bit sorted indices (sparse MDPs: ``x @ P`` runs as ``P^T @ x``)."""
        key = "support_T" if support else "T"
        if key not in self._cache:
            self._cache[key] = _index32((self.support if support else self.transitions).T.tocsr())
        return self._cache[key]

    def _policy_pattern(self, support: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
        """The pattern of ``P_pi^T`` (any policy), cached: ``(columns, row pointers, gather, merges)``.

        ``P^T[s', (s, a)]`` has sorted columns, so the states ``s = (s, a) // A`` of
        one row are sorted too and the actions to merge are adjacent: runs of
        entries, one run a stored entry of ``P_pi^T``.  ``gather`` holds the
        columns ``(s, a)`` of ``P^T`` as native integers (numpy gathers with them
        without a cast).  ``merges`` says how to sum a run (see :func:`_merge_runs`).
        """
        key = ("pattern_T", support)
        if key not in self._cache:
            PT = self._transposed(support)
            cols = (PT.indices // self._sizes[1]).astype(np.int32)  # type: ignore[attr-defined]
            first = np.ones(cols.size, dtype=bool)
            first[1:] = cols[1:] != cols[:-1]
            first[PT.indptr[:-1][np.diff(PT.indptr) > 0]] = True  # every row starts a run
            gather = PT.indices.astype(np.intp)
            if first.all():
                self._cache[key] = (cols, PT.indptr, gather, None)
            else:
                starts = np.flatnonzero(first)
                indptr = np.searchsorted(starts, PT.indptr).astype(np.int32)
                self._cache[key] = (cols[starts], indptr, gather, _merge_plan(starts, cols.size))
        return self._cache[key]

    # ------------------------------------------------------------------ products
    def step(self, x: np.ndarray, *, support: bool = False) -> np.ndarray:
        """``y[n, s'] = sum_{(s, a)} x[n, (s, a)] P[(s, a), s']`` for ``x[n, S·A]`` (or ``x[S·A]``).

        With ``support=True`` the 0/1 support of ``P`` replaces it (path counts).
        """
        x = np.asarray(x, dtype=float)
        if self.sparse:
            return (self._transposed(support) @ x.T).T
        return x @ (self.support if support else self.transitions)

    def expect(self, v: np.ndarray) -> np.ndarray:
        """``q[n, (s, a)] = sum_s' P[(s, a), s'] v[n, s']`` for ``v[n, S]`` (or ``v[S]``)."""
        v = np.asarray(v, dtype=float)
        return (self.transitions @ v.T).T

    def policy_matrix(self, weights: np.ndarray, *, support: bool = False, transposed: bool = False) -> Any:
        """``M[s, s'] = sum_a w[s, a] P[s, a, s']`` for one ``w[s, a]`` (a policy: ``P_pi``).

        Dense ``(S, S)`` for a dense MDP, CSR with 32-bit sorted indices for a
        sparse one (with ``support``: the 0/1 support of ``P``); ``transposed``
        gives ``M^T`` (for ``M^T x``), for a sparse MDP straight from the cached
        ``P^T`` and its pattern: one gather and multiply per stored entry, the
        actions of a pair ``(s', s)`` summed (no sparse product, no sort).
        """
        S, A = self._sizes  # type: ignore[attr-defined]
        w = np.asarray(weights, dtype=float).reshape(S * A)
        if self.sparse:
            if transposed:
                PT = self._transposed(support)
                cols, indptr, gather, merges = self._policy_pattern(support)
                data = np.take(w, gather, mode="clip")  # in range by construction; clip skips the check
                data *= PT.data
                if merges is not None:
                    data = _merge_runs(data, merges)
                import scipy.sparse as sp

                return sp.csr_array((data, cols, indptr), shape=(S, S))
            return _index32(self.policy_matrix(w, support=support, transposed=True).T.tocsr())  # sorted
        if transposed:
            return self.policy_matrix(weights, support=support).T
        t = (self.support if support else self.transitions).reshape(S, A, S)
        return np.matmul(w.reshape(S, 1, A), t)[:, 0]  # S products (1 x A)(A x S): BLAS, faster than einsum

    def edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Positive transitions ``(s, a, s', p)``, sorted by ``(s, a, s')``."""
        S, A = self._sizes  # type: ignore[attr-defined]
        t = self.transitions
        if self.sparse:
            rows = np.repeat(np.arange(S * A), np.diff(t.indptr))
            cols, p = t.indices.astype(np.int64), t.data
            keep = p > 0
            rows, cols, p = rows[keep], cols[keep], p[keep]
        else:
            rows, cols = np.nonzero(t > 0)
            p = t[rows, cols]
        return rows // A, rows % A, cols, p

    def sample_next(self, rng: np.random.Generator, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """One next state per pair: ``s'[i] ~ P(. | s[i], a[i])`` (inverse CDF; rows of the CSR when sparse)."""
        S, A = self._sizes  # type: ignore[attr-defined]
        r = np.asarray(s) * A + np.asarray(a)
        t = self.transitions
        if not self.sparse:
            return categorical(rng, t[r])
        if "cdf" not in self._cache:
            self._cache["cdf"] = np.cumsum(t.data)
            self._cache["widest"] = int(np.diff(t.indptr).max())
        cdf, widest = self._cache["cdf"], self._cache["widest"]
        lo, hi = t.indptr[r], t.indptr[r + 1]
        base = np.where(lo > 0, cdf[np.maximum(lo - 1, 0)], 0.0)
        top = cdf[hi - 1]
        u = base + rng.random(r.shape) * (top - base)
        if widest <= 64:  # a handful of successors: compare within each row (no search over every entry)
            pos = np.minimum(lo[:, None] + np.arange(widest), hi[:, None] - 1)
            k = lo + (cdf[pos] <= u[:, None]).sum(axis=1)
            k = np.minimum(k, hi - 1)
        else:
            k = np.clip(np.searchsorted(cdf, u, side="right"), lo, hi - 1)
        return t.indices[k].astype(np.int64)

    def to_sparse(self) -> "FiniteMDP":
        """The same MDP with CSR transitions (itself when already sparse)."""
        if self.sparse:
            return self
        import scipy.sparse as sp

        return FiniteMDP(sp.csr_array(self.transitions), self.rho0, self.horizon, self.states, self.actions, self.name)

    def to_dense(self) -> "FiniteMDP":
        """The same MDP with dense transitions (itself when already dense; refused when it would not fit)."""
        if not self.sparse:
            return self
        return FiniteMDP(self.P, self.rho0, self.horizon, self.states, self.actions, self.name)

    def with_horizon(self, horizon: int) -> "FiniteMDP":
        """The same MDP with another horizon (the transitions are shared, not copied)."""
        return FiniteMDP(self.transitions if self.sparse else self.P, self.rho0, horizon, self.states,
                         self.actions, self.name)

    def __hash__(self) -> int:  # arrays are not hashable; identity is enough
        return id(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FiniteMDP):
            return NotImplemented
        if (self.horizon, self.states, self.actions) != (other.horizon, other.states, other.actions):
            return False
        if not np.array_equal(self.rho0, other.rho0) or self.transitions.shape != other.transitions.shape:
            return False
        if self.sparse or other.sparse:
            import scipy.sparse as sp

            a, b = sp.csr_array(self.transitions), sp.csr_array(other.transitions)
            return (a != b).nnz == 0
        return bool(np.array_equal(self.transitions, other.transitions))

    def __repr__(self) -> str:
        kind = f"sparse, {self.nnz} non-zeros" if self.sparse else "dense"
        return (f"FiniteMDP(name={self.name!r}, states={self.n_states}, actions={self.n_actions}, "
                f"horizon={self.horizon}, {kind})")


def _dense_transitions(P: object) -> tuple[np.ndarray, int, int]:
    """Validate dense ``P[s, a, s']``; a read-only float64 array is kept as it is, anything else copied."""
    P = _as_array(P, "transitions")
    if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] == 0 or P.shape[1] == 0:
        raise fail("transitions", "must have shape (S, A, S) with S, A >= 1", got=f"shape {P.shape}")
    S, A, _ = P.shape
    P = check_distribution(P, "transitions", axis=-1)
    # a read-only float64 input is stored as it is (no second copy of a large P); anything else is copied,
    # so that no one can change the MDP after it was validated
    if P.flags.writeable or (P.base is not None and getattr(P.base, "flags", None) is not None
                             and P.base.flags.writeable):
        P = P.copy()
    P = np.ascontiguousarray(P)
    P.setflags(write=False)
    flat = P.reshape(S * A, S)
    flat.setflags(write=False)
    return flat, S, A


def _sparse_transitions(P: Any, actions: object) -> tuple[sp.csr_array, int, int]:
    """Validate sparse ``P[(s, a), s']`` of shape (S·A, S); return a read-only canonical CSR array."""
    import scipy.sparse as sp

    rows, S = P.shape
    if S == 0 or rows == 0 or rows % S:
        raise fail("transitions", "a sparse matrix must have shape (S*A, S) with S, A >= 1",
                          got=f"shape {P.shape}")
    A = rows // S
    if actions and hasattr(actions, "__len__") and not isinstance(actions, str) and len(actions) != A:
        raise fail("actions", f"must list {A} labels for a ({rows}, {S}) sparse matrix",
                          got=f"{len(actions)} labels")
    shared = (isinstance(P, (sp.csr_array, sp.csr_matrix)) and P.dtype == np.float64
              and P.has_canonical_format and not P.data.flags.writeable and not P.indices.flags.writeable
              and not P.indptr.flags.writeable)
    if shared:
        csr = sp.csr_array((P.data, P.indices, P.indptr), shape=P.shape, copy=False)
    else:
        try:
            csr = sp.csr_array(P, dtype=float, copy=True)
        except (TypeError, ValueError):
            raise fail("transitions", "must be a sparse matrix of numbers", got=f"dtype {P.dtype}") from None
        csr.sum_duplicates()
    data = csr.data
    bad = ~np.isfinite(data)
    if bad.any() or (data < 0).any():
        k = int(np.flatnonzero(bad | (data < 0))[0])
        r = int(np.searchsorted(csr.indptr, k, side="right") - 1)
        what = "must be finite" if bad[k] else "must be non-negative"
        raise fail(f"transitions[{r // A}, {r % A}, {int(csr.indices[k])}]", what, float(data[k]))
    if not shared:
        csr.eliminate_zeros()
    sums = np.bincount(np.repeat(np.arange(rows), np.diff(csr.indptr)), weights=csr.data, minlength=rows)
    off = np.abs(sums - 1.0) > PROB_ATOL
    if off.any():
        r = int(np.flatnonzero(off)[0])
        raise fail(f"transitions[{r // A}, {r % A}]", f"must sum to 1 within {PROB_ATOL:g}", float(sums[r]))
    csr = _index32(csr)
    for arr in (csr.data, csr.indices, csr.indptr):
        if arr.flags.writeable:
            arr.setflags(write=False)
    return csr, S, A


def _index32(csr: Any) -> Any:
    """``csr`` with 32-bit indices and row pointers where they fit (scipy's fast kernels; half the index bytes)."""
    if csr.indices.dtype == np.int32 and csr.indptr.dtype == np.int32:
        return csr
    if max(csr.nnz, *csr.shape) >= np.iinfo(np.int32).max:
        return csr
    import scipy.sparse as sp

    return sp.csr_array((csr.data, csr.indices.astype(np.int32), csr.indptr.astype(np.int32)), shape=csr.shape,
                        copy=False)


#: Runs longer than this are summed by ``np.add.reduceat`` itself (its order differs from a running sum there).
_RUN_MAX = 8


def _merge_plan(starts: np.ndarray, size: int) -> Any:
    """How :func:`_merge_runs` sums runs of entries that begin at ``starts`` (of ``size`` entries in all).

    ``(starts, firsts, seconds, rest)``: the run of each second entry (``firsts``)
    and its position (``seconds``); ``rest`` lists, for the k-th entries
    (k = 2, 3, ...), their runs' places in ``firsts`` and their positions.
    ``None`` in place of the plan when some run is longer than :data:`_RUN_MAX`.
    """
    lengths = np.diff(np.append(starts, size))
    if lengths.max() > _RUN_MAX:
        return (starts, None, None, None)
    firsts = np.flatnonzero(lengths > 1)
    rest = []
    for k in range(2, int(lengths.max())):
        place = np.flatnonzero(lengths[firsts] > k)
        rest.append((place, starts[firsts[place]] + k))
    return (starts, firsts, starts[firsts] + 1, rest)


def _merge_runs(data: np.ndarray, plan: Any) -> np.ndarray:
    """``np.add.reduceat(data, starts)``, bitwise, in a few vector operations for short runs.

    numpy sums a short run ``a0, a1, a2, ...`` as ``a0 + ((a1 + a2) + ...)``: the
    tail first, left to right, then added to the head; so does this (one gather
    per rank of entry within its run, no loop over runs).
    """
    starts, firsts, seconds, rest = plan
    if firsts is None:
        return np.add.reduceat(data, starts)
    out = np.take(data, starts)
    tail = np.take(data, seconds)
    for place, pos in rest:
        tail[place] += data[pos]
    out[firsts] += tail
    return out


def _as_array(x: object, field_name: str) -> np.ndarray:
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise fail(field_name, "must be a (non-ragged) array of numbers", got=_brief(x)) from None


def _brief(x: object) -> str:
    """What ``x`` is, shortly (an array may be too large to quote): a type, a length, a first item."""
    if isinstance(x, (list, tuple)):
        first = f", the first {shown(x[0], 40)}" if x else ""
        return f"a {type(x).__name__} of {len(x)} item{'' if len(x) == 1 else 's'}{first}"
    return shown(x, 60)


def _labels(labels: object, n: int, field_name: str) -> tuple[str, ...]:
    if labels is None or (isinstance(labels, (tuple, list)) and len(labels) == 0):
        return tuple(str(i) for i in range(n))
    if isinstance(labels, str) or not hasattr(labels, "__len__"):
        raise fail(field_name, f"must be a list of {n} labels", labels)
    out = tuple(str(x) for x in labels)  # type: ignore[attr-defined]
    if len(out) != n:
        raise fail(field_name, f"must list {n} labels, one for each", list(out))
    for i, v in enumerate(out):
        label(f"{field_name}[{i}]", v)
    return tuple(distinct(field_name, out, got=list(out)))
