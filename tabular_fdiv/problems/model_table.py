"""A toy-text model table read as a finite MDP, with its labels and grid layout.

:func:`toytext_mdp` reads ``env.unwrapped.P[s][a] = [(prob, next_state,
reward, terminated), ...]`` and ``env.unwrapped.initial_state_distrib`` into a
:class:`~tabular_fdiv.mdp.FiniteMDP` with the terminal handling described in
:mod:`tabular_fdiv.problems.toytext` (absorbing states, absorbing copies);
:func:`grid_layout` gives FrozenLake and CliffWalking their grid.  Gymnasium
is never imported here: any object with the same attributes works.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy import sparse

from .. import inputs
from ..errors import FdivError
from ..mdp import SPARSE_MIN_ENTRIES, FiniteMDP
from ..resources import FLOAT, require
from .record import MAX_HORIZON, GridLayout

__all__ = ["toytext_mdp", "grid_layout", "check_horizon", "TableError"]

#: Action labels of the known toy-text classes (by class name, so no import is needed).
_ACTIONS = {
    "FrozenLakeEnv": ("left", "down", "right", "up"),
    "CliffWalkingEnv": ("up", "right", "down", "left"),
    "TaxiEnv": ("south", "north", "east", "west", "pickup", "dropoff"),
}


class TableError(FdivError):
    """The environment was made but its model table is unusable (bad settings or not tabular)."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


class _Entries(NamedTuple):
    """The model table's entries, one per ``(prob, next_state, reward, terminated)`` tuple."""

    src: np.ndarray  #: the flat index ``s * A + a`` of the entry's row
    nxt: np.ndarray  #: its next state
    prob: np.ndarray  #: its probability
    rew: np.ndarray  #: its reward
    done: np.ndarray  #: whether it terminates


def check_horizon(horizon: object) -> int:
    """``T`` of a gymnasium problem: required, an integer in ``[1, MAX_HORIZON]``."""
    if horizon is None:
        raise FdivError("horizon: required for gymnasium environments (--horizon T)")
    return inputs.integer("horizon", horizon, 1, MAX_HORIZON)


def _env_name(env: Any) -> str:
    base = getattr(env, "unwrapped", env)
    spec = getattr(env, "spec", None) or getattr(base, "spec", None)
    return str(getattr(spec, "id", None) or type(base).__name__)


def _class_names(base: Any) -> set[str]:
    return {c.__name__ for c in type(base).__mro__}


def toytext_mdp(env: Any, horizon: int) -> tuple[FiniteMDP, np.ndarray, np.ndarray]:
    """The finite MDP of a toy-text environment, its expected reward and its absorbing states.

    Reads ``env.unwrapped.P`` and ``env.unwrapped.initial_state_distrib``
    (``isd`` in older versions) with the terminal handling of
    :mod:`tabular_fdiv.problems.toytext`.  Gymnasium itself is not imported
    here (a stand-in with the same attributes works).

    Returns:
        ``(mdp, R, absorbing)``: the MDP (``S`` table states plus the absorbing
        copies; labels as in :class:`~tabular_fdiv.problems.toytext.GymSettings`),
        the expected reward ``R[s, a] = sum prob * reward`` (0 at absorbing
        states), and the mask ``absorbing[s]`` of the states made absorbing and
        the copies.

    Raises:
        FdivError: no model table, a malformed table or initial distribution,
            a dense ``P`` over 2 GiB, or a bad horizon.
    """
    horizon = check_horizon(horizon)
    base = getattr(env, "unwrapped", env)
    name = _env_name(env)
    table, S, A = _model_table(base, name)
    entries = _read_entries(table, name, S, A)
    rho = _initial_distribution(base, name, S)
    made, copied = _absorbing_states(entries, rho > 0, S, A)
    S_total = S + copied.size
    _size_guard(name, S_total, A)
    target = np.arange(S)
    target[copied] = S + np.arange(copied.size)

    dest = np.where(entries.done, target[entries.nxt], entries.nxt)
    flat = np.zeros(S_total * A)
    np.add.at(flat, entries.src, entries.prob * entries.rew)
    R = flat.reshape(S_total, A)
    absorbing = np.zeros(S_total, dtype=bool)
    absorbing[:S] = made
    absorbing[S:] = True
    R[absorbing] = 0.0
    P = _table_transitions(entries.src, dest, entries.prob, absorbing, S_total, A)
    rho0 = np.zeros(S_total)
    rho0[:S] = rho / rho.sum()
    mdp = FiniteMDP(P, rho0, horizon, states=_all_state_labels(base, S, copied), actions=_action_labels(base, A),
                    name=name)
    absorbing.setflags(write=False)
    return mdp, R, absorbing


def _model_table(base: Any, name: str) -> tuple[Any, int, int]:
    """The model table ``base.P`` with its numbers of states and actions (read from ``P[0]``)."""
    table = getattr(base, "P", None)
    if (not isinstance(table, (Mapping, Sequence)) or isinstance(table, (str, bytes))
            or len(table) == 0):
        raise FdivError(f"env: {name} is not a tabular toy-text environment (no model table env.unwrapped.P)")
    if getattr(base, "fickle_passenger", False):
        raise TableError(f"env: {name} with fickle_passenger=True is not tabular (its destination changes "
                         "are not in the model table)",
                         "the fickle passenger's destination changes are not in the model table")
    S = len(table)
    try:
        A = len(table[0])
    except Exception:
        raise _bad_table(name, "P[0]", "missing or not a list of actions") from None
    if A == 0:
        raise _bad_table(name, "P[0]", "has no actions")
    _size_guard(name, S, A)
    return table, S, A


def _read_entries(table: Any, name: str, S: int, A: int) -> _Entries:
    """Every entry of every row ``P[s][a]``, checked, in the order of the table."""
    src: list[int] = []
    out: list[tuple[float, int, float, bool]] = []
    for s in range(S):
        try:
            row = table[s]
        except Exception:
            raise _bad_table(name, f"P[{s}]", "missing") from None
        if not hasattr(row, "__len__") or len(row) != A:
            raise _bad_table(name, f"P[{s}]", f"expected {A} actions")
        for a in range(A):
            try:
                entries = row[a]
            except Exception:
                raise _bad_table(name, f"P[{s}][{a}]", "missing") from None
            total = 0.0
            for entry in entries:
                checked = _entry(name, f"P[{s}][{a}]", entry, S)
                total += checked[0]
                src.append(s * A + a)
                out.append(checked)
            if abs(total - 1.0) > 1e-9:
                raise _bad_table(name, f"P[{s}][{a}]", f"probabilities sum to {total!r}, not 1")
    return _Entries(np.asarray(src, dtype=np.int64), np.asarray([e[1] for e in out], dtype=np.int64),
                    np.asarray([e[0] for e in out], dtype=float), np.asarray([e[2] for e in out], dtype=float),
                    np.asarray([e[3] for e in out], dtype=bool))


def _entry(name: str, where: str, entry: Any, S: int) -> tuple[float, int, float, bool]:
    """One ``(prob, next_state, reward, terminated)`` entry of row ``where``, checked and typed."""
    try:
        p, x, r, d = entry
        p, r, x = float(p), float(r), operator.index(x)
    except Exception:
        raise _bad_table(name, where, f"expected (prob, next_state, reward, terminated) "
                         f"entries (got {entry!r})") from None
    if not (math.isfinite(p) and 0.0 <= p <= 1.0 + 1e-12):
        raise _bad_table(name, where, f"probability {p!r} outside [0, 1]")
    if not 0 <= x < S:
        raise _bad_table(name, where, f"next state {x} outside [0, {S - 1}]")
    if not math.isfinite(r):
        raise _bad_table(name, where, f"reward {r!r} is not finite")
    return p, x, r, bool(d)


def _initial_distribution(base: Any, name: str, S: int) -> np.ndarray:
    """``initial_state_distrib`` (``isd`` in older versions), checked: ``S`` finite non-negative masses summing to 1."""
    isd = getattr(base, "initial_state_distrib", None)
    if isd is None:
        isd = getattr(base, "isd", None)
    try:
        rho = np.asarray(isd, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        rho = np.zeros(0)
    if (isd is None or rho.shape != (S,) or not np.all(np.isfinite(rho)) or np.any(rho < 0)
            or abs(rho.sum() - 1.0) > 1e-9):
        raise TableError(f"env: {name} has no valid initial state distribution over its {S} states "
                         "(env.unwrapped.initial_state_distrib)", "no valid initial state distribution")
    return rho


def _absorbing_states(entries: _Entries, initial: np.ndarray, S: int, A: int) -> tuple[np.ndarray, np.ndarray]:
    """``(made, copied)``: the mask of the states made absorbing themselves, and the states given an absorbing copy.

    The rule of the module docstring of :mod:`tabular_fdiv.problems.toytext`,
    applied until nothing changes.
    """
    src_state = entries.src // A
    pos = entries.prob > 0
    entered_term = np.zeros(S, dtype=bool)
    entered_term[entries.nxt[entries.done & pos]] = True
    made = np.zeros(S, dtype=bool)  # the states made absorbing themselves (fixpoint)
    while True:
        live = pos & ~entries.done & ~made[src_state]
        entered_live = np.zeros(S, dtype=bool)
        entered_live[entries.nxt[live]] = True
        new = entered_term & ~entered_live & ~initial
        if np.array_equal(new, made):
            break
        made = new
    return made, np.flatnonzero(entered_term & ~made)


def _all_state_labels(base: Any, S: int, copied: np.ndarray) -> tuple[str, ...]:
    """The table states' labels, then ``"<label>*"`` for each absorbing copy (indices where labels repeat)."""
    labels = _state_labels(base, S)
    labels = labels + tuple(f"{labels[x]}*" for x in copied)
    if len(set(labels)) != len(labels):
        labels = tuple(str(s) for s in range(S)) + tuple(f"{x}*" for x in copied)
    return labels


def _action_labels(base: Any, A: int) -> tuple[str, ...]:
    """The known class's action names where it has ``A`` actions, else ``"0", "1", ...``."""
    actions = _ACTIONS.get(next((n for n in _ACTIONS if n in _class_names(base)), ""), ())
    if len(actions) != A:
        actions = tuple(str(a) for a in range(A))
    return actions


def _bad_table(name: str, where: str, why: str) -> TableError:
    return TableError(f"env: {name} has a malformed model table at {where}: {why}",
                      f"malformed model table at {where}: {why}")


def _size_guard(name: str, S: int, A: int) -> None:
    """Refuse tables whose per-state work alone would not fit (the transitions themselves are sparse when large)."""
    require("env", 16.0 * S * A * FLOAT, f"the model of {name} ({S} states x {A} actions)")


def _table_transitions(src: np.ndarray, dest: np.ndarray, prob: np.ndarray, absorbing: np.ndarray, S: int,
                       A: int) -> Any:
    """``P[(s, a), s']`` from the table's entries: dense ``(S, A, S)`` while small, else CSR.

    Absorbing states loop on themselves; every row is renormalised (the table's
    rows sum to one within 1e-9; the MDP's check must never trip on rounding).
    """
    if float(S) * A * S <= SPARSE_MIN_ENTRIES:
        rows = np.zeros((S * A, S))
        np.add.at(rows, (src, dest), prob)
        P = rows.reshape(S, A, S)
        for x in np.flatnonzero(absorbing):
            P[x] = 0.0
            P[x, :, x] = 1.0
        P /= P.sum(axis=2, keepdims=True)
        return P
    keep = ~absorbing[src // A] & (prob > 0)
    loops = np.flatnonzero(absorbing)
    rows = np.concatenate([src[keep], (loops[:, None] * A + np.arange(A)).ravel()])
    cols = np.concatenate([dest[keep], np.repeat(loops, A)])
    vals = np.concatenate([prob[keep], np.ones(loops.size * A)])
    P = sparse.csr_array((vals, (rows, cols)), shape=(S * A, S))
    sums = np.asarray(P.sum(axis=1)).ravel()
    P.data /= np.repeat(sums, np.diff(P.indptr))
    return P


def _grid_shape(base: Any, S: int) -> tuple[int, int] | None:
    names = _class_names(base)
    shape: Any = None
    if "FrozenLakeEnv" in names and getattr(base, "desc", None) is not None:
        shape = np.shape(base.desc)
    elif "CliffWalkingEnv" in names:
        shape = tuple(getattr(base, "shape", (4, 12)))
    if shape is None or len(shape) != 2 or int(shape[0]) * int(shape[1]) != S:
        return None
    return int(shape[0]), int(shape[1])


def _state_labels(base: Any, S: int) -> tuple[str, ...]:
    grid = _grid_shape(base, S)
    if grid is not None:
        return tuple(f"{s // grid[1]},{s % grid[1]}" for s in range(S))
    if "TaxiEnv" in _class_names(base) and callable(getattr(base, "decode", None)):
        try:
            return tuple(",".join(str(int(v)) for v in base.decode(s)) for s in range(S))
        except Exception:  # pragma: no cover - a Taxi look-alike without the usual decode
            pass
    return tuple(str(s) for s in range(S))


def grid_layout(base: Any, mdp: FiniteMDP) -> GridLayout | None:
    """The grid layout of FrozenLake and CliffWalking (``None`` elsewhere)."""
    S = len(base.P)
    grid = _grid_shape(base, S)
    if grid is None:
        return None
    rows, cols = grid
    starts = np.flatnonzero(mdp.rho0 > 0)
    start = int(starts[0]) if starts.size == 1 else None
    marks: dict[int, str] = {}
    names = _class_names(base)
    if "FrozenLakeEnv" in names:
        desc = np.asarray(base.desc)
        for s in range(S):
            cell = desc[s // cols, s % cols]
            letter = cell.decode() if isinstance(cell, bytes) else str(cell)
            if letter in ("H", "G"):
                marks[s] = letter
    else:
        cliff = getattr(base, "_cliff", None)
        cliff = np.asarray(cliff, dtype=bool) if cliff is not None else None
        if cliff is None or cliff.shape != (rows, cols):
            cliff = np.zeros((rows, cols), dtype=bool)
            cliff[rows - 1, 1:-1] = True
        for r, c in np.argwhere(cliff):
            marks[int(r * cols + c)] = "C"
        marks[rows * cols - 1] = "G"
    return GridLayout(rows, cols, start=start, marks=marks)
