"""Finite-horizon MDPs without reward: ``<S, A, P, rho0, T>`` (paper, section 3)."""

from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

from .errors import FdivError

__all__ = ["FiniteMDP", "PROB_ATOL", "check_distribution"]

#: Absolute tolerance for "sums to one" on every probability vector.
PROB_ATOL = 1e-9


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
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise FdivError(f"{field_name}: must be a (non-ragged) array of numbers") from None
    if shape is not None and arr.shape != tuple(shape):
        raise FdivError(f"{field_name}: expected shape {tuple(shape)}, got {arr.shape}")
    if arr.size == 0:
        raise FdivError(f"{field_name}: must not be empty, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise FdivError(f"{field_name}{list(idx)}: must be finite, got {arr[idx]}")
    if (arr < 0).any():
        idx = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise FdivError(f"{field_name}{list(idx)}: must be non-negative, got {arr[idx]}")
    sums = arr.sum(axis=axis)
    off = np.abs(np.asarray(sums) - 1.0) > PROB_ATOL
    if np.any(off):
        idx = tuple(int(i) for i in np.argwhere(np.atleast_1d(off))[0])
        total = np.atleast_1d(sums)[idx]
        where = f"{list(idx)}" if np.ndim(sums) else ""
        raise FdivError(f"{field_name}{where}: must sum to 1 (tolerance {PROB_ATOL:g}), got {float(total)!r}")
    return arr


@dataclass(frozen=True)
class FiniteMDP:
    """A finite MDP with horizon ``T``, validated on construction.

    Attributes:
        P: transition probabilities ``P[s, a, s'] = P(s' | s, a)``, shape (S, A, S).
        rho0: initial state distribution ``rho0[s]``, shape (S,).
        horizon: ``T >= 1``, the number of actions in a trajectory
            ``tau = (s_0, a_1, s_1, ..., a_T, s_T)``.
        states: state labels, length S (default ``"0"``, ``"1"``, ...).
        actions: action labels, length A (default ``"0"``, ``"1"``, ...).
        name: a short name for tables.
    """

    P: np.ndarray
    rho0: np.ndarray
    horizon: int
    states: tuple[str, ...] = field(default=())
    actions: tuple[str, ...] = field(default=())
    name: str = "mdp"

    def __post_init__(self) -> None:
        P = _as_array(self.P, "transitions")
        if P.ndim != 3 or P.shape[0] != P.shape[2] or P.shape[0] == 0 or P.shape[1] == 0:
            raise FdivError(f"transitions: expected shape (S, A, S) with S, A >= 1, got {P.shape}")
        S, A, _ = P.shape
        P = check_distribution(P, "transitions", axis=-1)
        rho0 = check_distribution(self.rho0, "initial", shape=(S,))
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, (int, np.integer)):
            if not (isinstance(self.horizon, float) and self.horizon.is_integer()):
                raise FdivError(f"horizon: must be an integer >= 1, got {self.horizon!r}")
        horizon = int(self.horizon)
        if horizon < 1:
            raise FdivError(f"horizon: must be an integer >= 1, got {self.horizon!r}")
        states = _labels(self.states, S, "states")
        actions = _labels(self.actions, A, "actions")
        # a read-only float64 input is stored as it is (no second copy of a large P); anything else is copied,
        # so that no one can change the MDP after it was validated
        P = P.copy() if P.flags.writeable or P.base is not None and P.base.flags.writeable else P
        rho0 = rho0.copy()
        P.setflags(write=False)
        rho0.setflags(write=False)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "rho0", rho0)
        object.__setattr__(self, "horizon", horizon)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "name", str(self.name))

    @property
    def n_states(self) -> int:
        """S, the number of states."""
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        """A, the number of actions."""
        return self.P.shape[1]

    def with_horizon(self, horizon: int) -> "FiniteMDP":
        """The same MDP with another horizon."""
        return FiniteMDP(self.P, self.rho0, horizon, self.states, self.actions, self.name)

    def __hash__(self) -> int:  # arrays are not hashable; identity is enough
        return id(self)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FiniteMDP):
            return NotImplemented
        return (self.horizon == other.horizon and self.states == other.states
                and self.actions == other.actions and np.array_equal(self.P, other.P)
                and np.array_equal(self.rho0, other.rho0))


def _as_array(x: object, field_name: str) -> np.ndarray:
    try:
        return np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise FdivError(f"{field_name}: must be a (non-ragged) array of numbers") from None


def _labels(labels: object, n: int, field_name: str) -> tuple[str, ...]:
    if labels is None or (isinstance(labels, (tuple, list)) and len(labels) == 0):
        return tuple(str(i) for i in range(n))
    if isinstance(labels, str) or not hasattr(labels, "__len__"):
        raise FdivError(f"{field_name}: must be a list of {n} labels, got {labels!r}")
    out = tuple(str(x) for x in labels)  # type: ignore[union-attr]
    if len(out) != n:
        raise FdivError(f"{field_name}: expected {n} labels, got {len(out)}")
    if len(set(out)) != n:
        raise FdivError(f"{field_name}: labels must be distinct, got {list(out)}")
    return out

