"""Environments: the paper's bandit and gridworld, random MDPs, JSON files, gymnasium.

An :class:`ImitationProblem` bundles an MDP, the expert's (executed) policy and
a policy class, which is what the H1 experiments enumerate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
import inspect
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FdivError
from .mdp import FiniteMDP, check_distribution
from .policy import PolicySet, ProductClass, as_policy_batch, get_noise, noisy_choices

__all__ = [
    "ImitationProblem",
    "ENVIRONMENTS",
    "make_env",
    "bandit",
    "gridworld",
    "GRID_ACTIONS",
    "TRANSITION_NOISE",
    "random_mdp",
    "random_policies",
    "load_mdp_json",
    "mdp_to_json",
    "from_gymnasium",
]


@dataclass(frozen=True)
class ImitationProblem:
    """An MDP, an expert and a policy class to search.

    Attributes:
        mdp: the MDP.
        expert: the expert's executed policy ``pi*[s, a]``, shape (S, A).
        policy_class: the class: a :class:`ProductClass` (one option per
            state, never built whole unless asked) or an explicit
            :class:`PolicySet`; executed policies, control noise included.
        settings: the parameters that built it (for reports and JSON).
        grid_shape: (rows, cols) for gridworlds, else ``None``.
        start: the start state index for gridworlds, else ``None``.
    """

    mdp: FiniteMDP
    expert: np.ndarray
    policy_class: ProductClass | PolicySet
    settings: Mapping[str, Any] = field(default_factory=dict)
    grid_shape: tuple[int, int] | None = None
    start: int | None = None

    def __post_init__(self) -> None:
        expert = as_policy_batch(self.expert, self.mdp.n_states, self.mdp.n_actions, "expert")[0]
        object.__setattr__(self, "expert", expert)
        pc = self.policy_class
        shape = (len(pc.options), pc.options[0].shape[1]) if isinstance(pc, ProductClass) else pc.pi.shape[1:]
        if tuple(shape) != (self.mdp.n_states, self.mdp.n_actions):
            raise FdivError(f"policy class: expected policies over {self.mdp.n_states} states and "
                            f"{self.mdp.n_actions} actions, got {tuple(shape)}")

    @cached_property
    def policies(self) -> PolicySet:
        """The whole class as one array ``pi[n, s, a]`` (product classes up to 2**20 policies)."""
        pc = self.policy_class
        return pc.materialise() if isinstance(pc, ProductClass) else pc


def _check_eps(name: str, eps: float, lo: float = 0.0, hi: float = 1.0) -> float:
    try:
        value = float(eps)
    except (TypeError, ValueError):
        raise FdivError(f"{name}: must be a number, got {eps!r}") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise FdivError(f"{name}: must lie in [{lo:g}, {hi:g}], got {eps!r}")
    return value


# ------------------------------------------------------------------ bandit
def bandit(eps: float = 0.28, *, noise: str = "uniform") -> ImitationProblem:
    """The paper's bandit: one state, actions a, b, c, horizon 1.

    The expert picks a or b with probability 1/2 each.  The class is
    {A, B, M}: A picks a, B picks b, M draws (a, b, c) with probabilities
    (eps, eps, 1 - 2 eps).  Control noise ``noise`` at level ``eps`` is applied
    to the expert, A and B; M's distribution is the paper's, as it stands.

    Args:
        eps: the paper's eps0, in [0, 0.5] (so that M is a distribution).
        noise: control-noise model name (see :data:`~tabular_fdiv.policy.NOISE_MODELS`).
    """
    eps = _check_eps("eps", eps, 0.0, 0.5)
    model = get_noise(noise)
    mdp = FiniteMDP(np.ones((1, 3, 1)), np.ones(1), 1, states=("s",), actions=("a", "b", "c"), name="bandit")
    expert = model(np.array([[0.5, 0.5, 0.0]]), eps)
    chosen = model(np.eye(3)[:2], eps)  # A, B
    M = np.array([[eps, eps, 1.0 - 2.0 * eps]])
    cls = ProductClass((np.concatenate([chosen, M]),), (("A", "B", "M"),))
    return ImitationProblem(mdp, expert, cls, {"env": "bandit", "eps": eps, "noise": model.name})


# --------------------------------------------------------------- gridworld
#: Gridworld action labels, in index order.
GRID_ACTIONS = ("up", "right", "down", "left")
_MOVES = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])
_LETTERS = "URDL"

#: How a gridworld move slips with probability eps2.
TRANSITION_NOISE = {
    "random": "the move is replaced by one in a uniformly random direction (all four)",
    "perpendicular": "the move is replaced by one of the two perpendicular directions",
    "stay": "the agent stays where it is",
}


def _parse_cell(cell: Sequence[int] | str, rows: int, cols: int, name: str) -> tuple[int, int]:
    parts = cell.split(",") if isinstance(cell, str) else cell  # "row,col" from the command line
    try:
        r, c = (int(parts[0]), int(parts[1]))
        if len(parts) != 2:
            raise ValueError
    except (TypeError, ValueError, IndexError):
        raise FdivError(f"{name}: must be a (row, col) pair, got {cell!r}") from None
    if not (0 <= r < rows and 0 <= c < cols):
        raise FdivError(f"{name}: cell {cell!r} lies outside the {rows}x{cols} grid")
    return r, c


def gridworld(eps1: float = 0.14, eps2: float = 0.15, *, horizon: int = 6,
              noise: str = "uniform", transition_noise: str = "random",
              start: Sequence[int] | str | None = None, terminal: Sequence[int] | str | None = None,
              centre: Sequence[int] | str | None = None, expert_centre_action: str = "up",
              rows: int = 3, cols: int = 3,
              obstacles: Sequence[Sequence[int] | str] = ()) -> ImitationProblem:
    """The paper's gridworld: a start S, a terminal T, an undesirable centre.

    Cells are (row, col) with row 0 at the top; state index ``row * cols + col``.
    Moving off the grid leaves the agent in place; T is absorbing.

    The expert has two modes with probability 1/2 each (see
    :func:`_expert_choices`): with S and T in one column it goes round the
    centre on either side (on the default 3x3: left, up, up, right or right,
    up, up, left); with S and T in different columns (e.g. the corners) it
    takes the two L-shaped paths.  At the centre, which it never visits, it
    takes ``expert_centre_action``.  At T every policy, the
    expert's too, is uniform (T is absorbing, so the action there only matters
    through the shared uniform distribution).

    The class: one of up / right / down / left at every non-terminal state,
    ``4 ** (rows * cols - 1)`` policies (65,536 on 3x3), each executed under
    control noise.

    Args:
        eps1: control noise of the policies, expert included, in [0, 1].
        eps2: transition noise, in [0, 1].
        horizon: T, the number of moves in a trajectory.
        noise: control-noise model name.
        transition_noise: one of :data:`TRANSITION_NOISE`.
        start, terminal, centre: cells (row, col), or "row,col" strings;
            defaults: the bottom row's middle cell, the top row's middle cell,
            the grid's middle cell ((2, 1), (0, 1), (1, 1) on 3x3).
        expert_centre_action: the expert's action at the centre.
        rows, cols: the grid size (the paper's is 3x3), each >= 2.
        obstacles: cells that cannot be entered (a move into one leaves the
            agent in place); they stay states, unreachable, with one option.
    """
    eps1 = _check_eps("eps1", eps1)
    eps2 = _check_eps("eps2", eps2)
    model = get_noise(noise)
    if transition_noise not in TRANSITION_NOISE:
        raise FdivError(f"transition_noise: unknown model {transition_noise!r} "
                        f"(known: {', '.join(TRANSITION_NOISE)})")
    if expert_centre_action not in GRID_ACTIONS:
        raise FdivError(f"expert_centre_action: unknown action {expert_centre_action!r} "
                        f"(known: {', '.join(GRID_ACTIONS)})")
    for nm, v in (("rows", rows), ("cols", cols)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
            raise FdivError(f"{nm}: must be an integer >= 2, got {v!r}")
    mid = (cols - 1) // 2
    s_r, s_c = _parse_cell((rows - 1, mid) if start is None else start, rows, cols, "start")
    t_r, t_c = _parse_cell((0, mid) if terminal is None else terminal, rows, cols, "terminal")
    c_r, c_c = _parse_cell(((rows - 1) // 2, mid) if centre is None else centre, rows, cols, "centre")
    blocked = {_parse_cell(o, rows, cols, "obstacles") for o in obstacles}
    if (s_r, s_c) in blocked or (t_r, t_c) in blocked:
        raise FdivError(f"obstacles: must not cover the start or the terminal, got {list(obstacles)!r}")
    if (s_r, s_c) == (t_r, t_c):
        raise FdivError(f"terminal: must differ from start, got {terminal!r}")
    if s_c == t_c and s_c in (0, cols - 1):
        raise FdivError(f"start: with start and terminal in one column that column must be an inner "
                        f"one (the expert goes round on both sides), got start {start!r}")
    if s_r == t_r:
        raise FdivError(f"terminal: must lie in another row than start, got start {start!r} "
                        f"and terminal {terminal!r}")
    S, A = rows * cols, 4
    idx = lambda r, c: r * cols + c  # noqa: E731

    # Deterministic move kernel D[s, m, s'], then slips.
    D = np.zeros((S, A, S))
    for r in range(rows):
        for c in range(cols):
            for m, (dr, dc) in enumerate(_MOVES):
                nr, nc = r + dr, c + dc
                if not (0 <= nr < rows and 0 <= nc < cols) or (nr, nc) in blocked:
                    nr, nc = r, c
                D[idx(r, c), m, idx(nr, nc)] = 1.0
    if transition_noise == "random":
        slip = np.full((A, A), 1.0 / A)
    elif transition_noise == "perpendicular":
        slip = np.array([[0, .5, 0, .5], [.5, 0, .5, 0], [0, .5, 0, .5], [.5, 0, .5, 0]])
    else:
        slip = None
    if slip is None:
        stay = np.broadcast_to(np.eye(S)[:, None, :], (S, A, S))
        P = (1.0 - eps2) * D + eps2 * stay
    else:
        P = (1.0 - eps2) * D + eps2 * np.einsum("mk,skt->smt", slip, D)
    T = idx(t_r, t_c)
    P[T] = 0.0
    P[T, :, T] = 1.0
    rho0 = np.zeros(S)
    rho0[idx(s_r, s_c)] = 1.0
    labels = tuple(f"{r},{c}" for r in range(rows) for c in range(cols))
    mdp = FiniteMDP(P, rho0, horizon, states=labels, actions=GRID_ACTIONS, name="gridworld")

    uniform = np.full(A, 1.0 / A)
    chosen = _expert_choices(rows, cols, (s_r, s_c), (t_r, t_c))
    chosen[idx(c_r, c_c)] = np.eye(A)[GRID_ACTIONS.index(expert_centre_action)]
    expert = model(chosen, eps1)
    expert[T] = uniform

    moves = noisy_choices(A, model, eps1)
    fixed = {T} | {idx(r, c) for r, c in blocked}
    for s in fixed:
        expert[s] = uniform
    options = tuple(uniform[None] if s in fixed else moves for s in range(S))
    labels = tuple((("T" if s == T else "#"),) if s in fixed else tuple(_LETTERS) for s in range(S))

    def name(choice: np.ndarray) -> str:
        cells = [labels[s][0] if s in fixed else _LETTERS[choice[s]] for s in range(S)]
        return "/".join("".join(cells[r * cols:(r + 1) * cols]) for r in range(rows))

    policies = ProductClass(options, labels, namer=name)
    settings = {"env": "gridworld", "eps1": eps1, "eps2": eps2, "horizon": mdp.horizon,
                "noise": model.name, "transition_noise": transition_noise,
                "start": [s_r, s_c], "terminal": [t_r, t_c], "centre": [c_r, c_c],
                "expert_centre_action": expert_centre_action, "rows": rows, "cols": cols,
                "obstacles": sorted([list(b) for b in blocked])}
    return ImitationProblem(mdp, expert, policies, settings, grid_shape=(rows, cols), start=idx(s_r, s_c))


def _expert_choices(rows: int, cols: int, start: tuple[int, int], terminal: tuple[int, int]) -> np.ndarray:
    """The two-mode expert's chosen actions ``chosen[s, a]`` (before control noise).

    Same column (the paper's cartoon): mode 1 steps left, walks the column left
    of S to T's row and turns right into T; mode 2 mirrors it on the right.
    Different columns: mode 1 walks vertically to T's row, then horizontally;
    mode 2 horizontally to T's column, then vertically (the two L-shaped
    paths).  At S the two first moves have probability 1/2 each; every other
    state takes the move of the mode path it lies on, or else a vertical move
    towards T's row (a horizontal one once in that row).
    """
    (s_r, s_c), (t_r, t_c) = start, terminal
    vert = 0 if t_r < s_r else 2

    def towards(r: int, c: int) -> int:
        if r != t_r:
            return vert
        return 1 if t_c > c else 3

    chosen = np.zeros((rows * cols, 4))
    for r in range(rows):
        for c in range(cols):
            if s_c == t_c and c != s_c:
                move = vert if r != t_r else (1 if c < s_c else 3)
            elif s_c != t_c and r == s_r and c != s_c and (c - s_c) * (t_c - s_c) > 0:
                move = vert if c == t_c else (1 if t_c > s_c else 3)  # horizontal-first mode
            else:
                move = towards(r, c)
            chosen[r * cols + c, move] = 1.0
    horizontal = [1, 3] if s_c == t_c else [1 if t_c > s_c else 3]
    first = horizontal if s_c == t_c else [vert, horizontal[0]]
    chosen[s_r * cols + s_c] = 0.0
    chosen[s_r * cols + s_c, first] = 0.5
    return chosen


#: Environments by name, for the command line.
ENVIRONMENTS = {"bandit": bandit, "gridworld": gridworld}


def make_env(name: str, **kwargs: Any) -> ImitationProblem:
    """Build a named environment (``bandit`` or ``gridworld``) with keyword settings.

    ``eps`` names the control noise of either environment (``eps1`` of the gridworld).
    """
    key = str(name).strip().lower()
    if key not in ENVIRONMENTS:
        raise FdivError(f"env: unknown environment {name!r} (known: {', '.join(ENVIRONMENTS)})")
    build = ENVIRONMENTS[key]
    if key == "gridworld" and "eps" in kwargs:  # --eps is the control noise of either env
        kwargs["eps1"] = kwargs.pop("eps")
    allowed = inspect.signature(build).parameters
    for k in kwargs:
        if k not in allowed:
            raise FdivError(f"{k}: not a setting of the {key} environment (settings: {', '.join(allowed)})")
    return build(**kwargs)


# ------------------------------------------------------------ random MDPs
def _random_simplex(rng: np.random.Generator, shape: tuple[int, ...], n: int, sparsity: float) -> np.ndarray:
    """Dirichlet(1) rows of length n with entries dropped at rate ``sparsity`` (one always kept)."""
    x = rng.dirichlet(np.ones(n), size=shape)
    if sparsity > 0:
        drop = rng.random(x.shape) < sparsity
        np.put_along_axis(drop, rng.integers(n, size=shape)[..., None], False, axis=-1)
        x = np.where(drop, 0.0, x)
        x /= x.sum(axis=-1, keepdims=True)
    return x


def random_mdp(rng: np.random.Generator, n_states: int, n_actions: int, horizon: int, *,
               sparsity: float = 0.0) -> FiniteMDP:
    """A random MDP: Dirichlet(1) transition rows and initial distribution.

    Args:
        rng: the random generator (the only source of randomness).
        n_states, n_actions, horizon: sizes, each >= 1.
        sparsity: probability that an entry is set to zero (one entry per row
            is always kept), in [0, 1).
    """
    for nm, v in (("n_states", n_states), ("n_actions", n_actions), ("horizon", horizon)):
        if int(v) < 1:
            raise FdivError(f"{nm}: must be >= 1, got {v!r}")
    sparsity = _check_eps("sparsity", sparsity, 0.0, 1.0)
    P = _random_simplex(rng, (n_states, n_actions), n_states, sparsity)
    rho0 = _random_simplex(rng, (1,), n_states, sparsity)[0]
    return FiniteMDP(P, rho0, horizon, name="random")


def random_policies(rng: np.random.Generator, mdp: FiniteMDP, n: int, *, sparsity: float = 0.0) -> np.ndarray:
    """``n`` random stochastic policies ``pi[n, s, a]`` (Dirichlet(1) rows, optional zeros)."""
    return _random_simplex(rng, (n, mdp.n_states), mdp.n_actions, _check_eps("sparsity", sparsity, 0.0, 1.0))


# ------------------------------------------------------------------- files
_REQUIRED = ("horizon", "initial", "transitions", "policies")
_OPTIONAL = ("states", "actions", "name")


def load_mdp_json(source: str | Path | Mapping[str, Any]) -> tuple[FiniteMDP, dict[str, np.ndarray]]:
    """Read the JSON MDP format.

    ``{"horizon": int, "initial": [S], "transitions": [S][A][S],
    "policies": {"name": [S][A], ...}}`` with optional ``"states"``,
    ``"actions"`` (label lists) and ``"name"``.

    Args:
        source: a path, or an already parsed mapping.

    Returns:
        The MDP and the named policies (each of shape (S, A)).

    Raises:
        FdivError: unreadable file, malformed JSON, missing or unknown keys, or
            any invalid field; the message names the field and value.
    """
    if isinstance(source, Mapping):
        doc: Any = source
        where = "mdp"
    else:
        path = Path(source)
        where = str(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise FdivError(f"mdp: cannot read {where}: {e.strerror or e}") from None
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise FdivError(f"mdp: malformed JSON in {where} at line {e.lineno} column {e.colno}: {e.msg}") from None
    if not isinstance(doc, Mapping):
        raise FdivError(f"mdp: the top level of {where} must be an object, got {type(doc).__name__}")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise FdivError(f"mdp: missing key {missing[0]!r} in {where}")
    unknown = [k for k in doc if k not in _REQUIRED + _OPTIONAL]
    if unknown:
        raise FdivError(f"mdp: unknown key {unknown[0]!r} in {where} "
                        f"(allowed: {', '.join(_REQUIRED + _OPTIONAL)})")
    horizon = doc["horizon"]
    if isinstance(horizon, bool) or not isinstance(horizon, int):
        raise FdivError(f"horizon: must be an integer >= 1, got {horizon!r}")
    mdp = FiniteMDP(doc["transitions"], doc["initial"], horizon,
                    states=doc.get("states") or (), actions=doc.get("actions") or (),
                    name=str(doc.get("name", "mdp")))
    pols = doc["policies"]
    if not isinstance(pols, Mapping) or not pols:
        raise FdivError("policies: must be a non-empty object mapping names to [S][A] arrays")
    policies = {}
    for name, pi in pols.items():
        policies[str(name)] = check_distribution(pi, f"policies.{name}", shape=(mdp.n_states, mdp.n_actions))
    return mdp, policies


def mdp_to_json(mdp: FiniteMDP, policies: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The JSON MDP document for ``mdp`` and named policies (inverse of :func:`load_mdp_json`)."""
    return {
        "name": mdp.name,
        "horizon": mdp.horizon,
        "states": list(mdp.states),
        "actions": list(mdp.actions),
        "initial": mdp.rho0.tolist(),
        "transitions": mdp.P.tolist(),
        "policies": {k: np.asarray(v, dtype=float).tolist() for k, v in policies.items()},
    }


# -------------------------------------------------------------- gymnasium
def from_gymnasium(env: Any, horizon: int) -> FiniteMDP:
    """A :class:`FiniteMDP` from a gymnasium toy-text environment (FrozenLake, Taxi, CliffWalking).

    Reads the model table ``env.unwrapped.P[s][a] = [(prob, next_state, reward,
    terminated), ...]`` and the initial distribution ``env.unwrapped.initial_state_distrib``
    (``isd`` in older versions).  A transition flagged ``terminated`` leads to
    its next state, which is made absorbing.  Rewards are dropped (the paper's
    MDPs have none).  Gymnasium itself is not imported here.
    """
    base = getattr(env, "unwrapped", env)
    table = getattr(base, "P", None)
    if not isinstance(table, Mapping):
        raise FdivError("env: expected a toy-text environment with a model table env.unwrapped.P")
    S = len(table)
    A = len(table[0])
    P = np.zeros((S, A, S))
    absorbing: set[int] = set()
    for s in range(S):
        for a in range(A):
            for prob, nxt, _reward, done in table[s][a]:
                P[s, a, int(nxt)] += float(prob)
                if done:
                    absorbing.add(int(nxt))
    for s in absorbing:
        P[s] = 0.0
        P[s, :, s] = 1.0
    isd = getattr(base, "initial_state_distrib", getattr(base, "isd", None))
    if isd is None:
        raise FdivError("env: the environment has no initial_state_distrib")
    name = getattr(getattr(env, "spec", None), "id", None) or type(base).__name__
    return FiniteMDP(P, np.asarray(isd, dtype=float), horizon, name=str(name))
