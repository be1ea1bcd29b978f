"""Environment factories: the paper's bandit and gridworld, random MDPs, JSON files, gymnasium.

Each factory is a typed settings record (:class:`BanditSettings`,
:class:`GridworldSettings`, :class:`FileSettings`, and
:class:`~tabular_fdiv.toytext.GymSettings`) whose ``build()`` returns the
whole :class:`~tabular_fdiv.problem.Problem`: MDP, expert, class, parametric
family, mode classifier and layout.  :func:`make_problem` finds the factory by
name, like gymnasium's registry, and refuses options the factory does not take.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
import itertools
import json
import math
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from .errors import FdivError
from .mdp import SPARSE_MIN_ENTRIES, FiniteMDP, check_distribution
from .policy import PolicySet, ProductClass, get_noise
from .problem import ClassSpec, GridLayout, Modes, Problem, Settings, check_eps, check_int, deterministic_class
from .resources import FLOAT, PY_FLOAT, require

__all__ = [
    "Problem",
    "BanditSettings",
    "GridworldSettings",
    "FileSettings",
    "ENVIRONMENTS",
    "make_problem",
    "bandit",
    "gridworld",
    "GRID_ACTIONS",
    "TRANSITION_NOISE",
    "random_mdp",
    "random_sparse_mdp",
    "random_policies",
    "load_mdp_json",
    "load_problem",
    "mdp_to_json",
    "problem_to_json",
    "MAX_HORIZON",
]

#: Largest horizon a factory or a file accepts.
MAX_HORIZON = 1_000_000


def _check_int(name: str, value: object, lo: int, hi: int | None = None) -> int:
    """:func:`~tabular_fdiv.problem.check_int`, showing a bad value as the JSON file spells it."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise FdivError(f"{name}: must be an integer >= {lo}, got {_json(value)}")
    return check_int(name, value, lo, hi)


def _json(x: object, width: int = 80) -> str:
    """A value as the JSON file spells it (``null``, ``true``, ``"3"``), shortened; Python's repr where JSON has none."""
    try:
        text = json.dumps(x, allow_nan=True)
    except (TypeError, ValueError):
        text = repr(x)
    return text if len(text) <= width else text[: width - 3] + "..."


# ------------------------------------------------------------------ bandit
@dataclass(frozen=True)
class BanditSettings(Settings):
    """The paper's bandit (section 6.1).

    Attributes:
        eps: the paper's eps0, in [0, 0.5] (so that M is a distribution).
        noise: control-noise model of the expert, A and B.
    """

    kind: ClassVar[str] = "bandit"
    eps: float = 0.28
    noise: str = "uniform"

    def __post_init__(self) -> None:
        object.__setattr__(self, "eps", check_eps("eps", self.eps, 0.0, 0.5))
        object.__setattr__(self, "noise", get_noise(self.noise).name)

    def build(self) -> Problem:
        """One state, actions a, b, c, horizon 1; the class {A, B, M}.

        The expert picks a or b with probability 1/2 each.  A picks a, B picks
        b, M draws (a, b, c) with probabilities (eps, eps, 1 - 2 eps).  Control
        noise at level ``eps`` is applied to the expert, A and B; M's
        distribution is the paper's, as it stands.  Modes: a and b.
        """
        from .parametric import bandit_family

        eps, model = self.eps, get_noise(self.noise)
        mdp = FiniteMDP(np.ones((1, 3, 1)), np.ones(1), 1, states=("s",), actions=("a", "b", "c"), name="bandit")
        expert = model(np.array([[0.5, 0.5, 0.0]]), eps)
        chosen = model(np.eye(3)[:2], eps)  # A, B
        M = np.array([[eps, eps, 1.0 - 2.0 * eps]])
        cls = ProductClass((np.concatenate([chosen, M]),), (("A", "B", "M"),))
        modes = Modes(("a", "b"), np.eye(3, dtype=bool)[:2, None, :], np.ones((1, 3), dtype=bool))
        return Problem(mdp, expert, cls, self, ClassSpec("listed", model.name, eps),
                       family_factory=partial(bandit_family, noise=model.name, eps=eps),
                       family_options=("mapping",), modes=modes)


def bandit(eps: float = 0.28, *, noise: str = "uniform") -> Problem:
    """The paper's bandit (see :class:`BanditSettings`)."""
    return BanditSettings(eps, noise).build()


# --------------------------------------------------------------- gridworld
#: Gridworld action labels, in index order.
GRID_ACTIONS = ("up", "right", "down", "left")
_MOVES = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])

#: How a gridworld move slips with probability eps2.
TRANSITION_NOISE = {
    "random": "the move is replaced by one in a uniformly random direction (all four)",
    "perpendicular": "the move is replaced by one of the two perpendicular directions",
    "stay": "the agent stays where it is",
}


def _parse_cell(cell: Sequence[int] | str, rows: int, cols: int, name: str) -> tuple[int, int]:
    parts = cell.split(",") if isinstance(cell, str) else cell  # "row,col" from the command line
    try:
        if isinstance(parts, (str, bytes)) or len(parts) != 2:
            raise ValueError
        if any(isinstance(p, bool) or isinstance(p, float) for p in parts):
            raise ValueError
        r, c = (int(parts[0]), int(parts[1]))
    except (TypeError, ValueError, IndexError):
        raise FdivError(f"{name}: must be a (row, col) pair, got {cell!r}") from None
    if not (0 <= r < rows and 0 <= c < cols):
        raise FdivError(f"{name}: cell {cell!r} lies outside the {rows}x{cols} grid")
    return r, c


@dataclass(frozen=True)
class GridworldSettings(Settings):
    """The paper's gridworld: a start S, a terminal T, an undesirable centre.

    Cells are (row, col) with row 0 at the top; state index ``row * cols + col``.
    Moving off the grid leaves the agent in place; T is absorbing.

    The expert has two modes with probability 1/2 each (see
    :func:`_expert_choices`): with S and T in one column it goes round the
    centre on either side (on the default 3x3: left, up, up, right or right,
    up, up, left); with S and T in different columns (e.g. the corners) it
    takes the two L-shaped paths.  At the centre, which it never visits, it
    takes ``expert_centre_action``.  At T every policy, the expert's too, is
    uniform (T is absorbing, so the action there only matters through the
    shared uniform distribution).

    The class: one of up / right / down / left at every non-terminal state,
    ``4 ** (rows * cols - 1)`` policies (65,536 on 3x3), each executed under
    control noise.  Modes: the side columns (left and right of the start's
    column); shares are taken over every state but the start and the terminal.

    Attributes:
        eps: control noise of the policies, expert included (the paper's eps1), in [0, 1].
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

    kind: ClassVar[str] = "gridworld"
    eps: float = 0.14
    eps2: float = 0.15
    horizon: int = 6
    noise: str = "uniform"
    transition_noise: str = "random"
    start: Any = None
    terminal: Any = None
    centre: Any = None
    expert_centre_action: str = "up"
    rows: int = 3
    cols: int = 3
    obstacles: Any = ()

    def __post_init__(self) -> None:
        put = partial(object.__setattr__, self)
        put("eps", check_eps("eps", self.eps))
        put("eps2", check_eps("eps2", self.eps2))
        put("horizon", _check_int("horizon", self.horizon, 1, MAX_HORIZON))
        put("noise", get_noise(self.noise).name)
        if self.transition_noise not in TRANSITION_NOISE:
            raise FdivError(f"transition_noise: unknown model {self.transition_noise!r} "
                            f"(known: {', '.join(TRANSITION_NOISE)})")
        if self.expert_centre_action not in GRID_ACTIONS:
            raise FdivError(f"expert_centre_action: unknown action {self.expert_centre_action!r} "
                            f"(known: {', '.join(GRID_ACTIONS)})")
        rows = _check_int("rows", self.rows, 2, 4096)
        cols = _check_int("cols", self.cols, 2, 4096)
        mid = (cols - 1) // 2
        start = _parse_cell((rows - 1, mid) if self.start is None else self.start, rows, cols, "start")
        terminal = _parse_cell((0, mid) if self.terminal is None else self.terminal, rows, cols, "terminal")
        centre = _parse_cell(((rows - 1) // 2, mid) if self.centre is None else self.centre, rows, cols, "centre")
        if isinstance(self.obstacles, (str, bytes)):
            raise FdivError(f"obstacles: must be a list of cells, got {self.obstacles!r}")
        blocked = tuple(sorted({_parse_cell(o, rows, cols, "obstacles") for o in self.obstacles}))
        if start in blocked or terminal in blocked:
            raise FdivError(f"obstacles: must not cover the start or the terminal, got {list(self.obstacles)!r}")
        if start == terminal:
            raise FdivError(f"terminal: must differ from start, got {self.terminal!r}")
        if start[1] == terminal[1] and start[1] in (0, cols - 1):
            raise FdivError(f"start: with start and terminal in one column that column must be an inner "
                            f"one (the expert goes round on both sides), got start {self.start!r}")
        if start[0] == terminal[0]:
            raise FdivError(f"terminal: must lie in another row than start, got start {self.start!r} "
                            f"and terminal {self.terminal!r}")
        for name, v in (("rows", rows), ("cols", cols), ("start", start), ("terminal", terminal),
                        ("centre", centre), ("obstacles", blocked)):
            put(name, v)

    def build(self) -> Problem:
        """The MDP, the two-mode expert, the one-move-per-state class, the cosine family, modes, layout."""
        from .parametric import gridworld_family

        rows, cols, eps2 = self.rows, self.cols, self.eps2
        (s_r, s_c), (t_r, t_c), (c_r, c_c) = self.start, self.terminal, self.centre
        blocked = set(self.obstacles)
        S, A = rows * cols, 4
        idx = lambda r, c: r * cols + c  # noqa: E731
        P = _grid_transitions(rows, cols, blocked, idx(t_r, t_c), self.transition_noise, eps2)
        T = idx(t_r, t_c)
        rho0 = np.zeros(S)
        rho0[idx(s_r, s_c)] = 1.0
        labels = tuple(f"{r},{c}" for r in range(rows) for c in range(cols))
        mdp = FiniteMDP(P, rho0, self.horizon, states=labels, actions=GRID_ACTIONS, name="gridworld")

        model = get_noise(self.noise)
        uniform = np.full(A, 1.0 / A)
        chosen = _expert_choices(rows, cols, (s_r, s_c), (t_r, t_c))
        chosen[idx(c_r, c_c)] = np.eye(A)[GRID_ACTIONS.index(self.expert_centre_action)]
        expert = model(chosen, self.eps)
        marks = {T: "T"} | {idx(r, c): "#" for r, c in blocked}
        expert[list(marks)] = uniform
        spec = ClassSpec("deterministic", model.name, self.eps)
        layout = GridLayout(rows, cols, start=idx(s_r, s_c), marks=marks, centre=idx(c_r, c_c))
        policies = deterministic_class(mdp, spec, fixed={s: (uniform, m) for s, m in marks.items()}, layout=layout)
        # modes: the side columns, over every state but the start and the terminal
        col = np.arange(S) % cols
        scope = np.ones(S, dtype=bool)
        scope[[idx(s_r, s_c), T]] = False
        masks = np.stack([(col < s_c) & scope, (col > s_c) & scope])[:, :, None].repeat(A, axis=2)
        modes = Modes(("left", "right"), masks, scope[:, None].repeat(A, axis=1))
        return Problem(mdp, expert, policies, self, spec, family_factory=partial(gridworld_family, mdp, policies,
                                                                                model.name, self.eps),
                       modes=modes, layout=layout)


#: How each move slips with probability eps2 (rows: intended move, columns: the move taken), per model.
_SLIPS = {"random": np.full((4, 4), 0.25),
          "perpendicular": np.array([[0, .5, 0, .5], [.5, 0, .5, 0], [0, .5, 0, .5], [.5, 0, .5, 0]])}


def _grid_transitions(rows: int, cols: int, blocked: set, terminal: int, slip: str, eps2: float) -> Any:
    """The gridworld's ``P``: dense ``(S, A, S)`` while small, else a sparse ``(S·A, S)`` CSR (at most 5 successors).

    A move into a wall or an obstacle stays; with probability ``eps2`` the move
    slips (``random``: a uniform move, ``perpendicular``: a perpendicular one,
    ``stay``: no move); the terminal absorbs.  Built from the (S, A) table of
    deterministic successors, without a Python loop over cells.
    """
    S, A = rows * cols, 4
    require("rows, cols", 10.0 * S * A * A * (FLOAT + 8), f"the transitions of a {rows}x{cols} gridworld")
    r, c = np.divmod(np.arange(S), cols)
    free = np.ones((rows, cols), dtype=bool)
    for br, bc in blocked:
        free[br, bc] = False
    nxt = np.empty((S, A), dtype=np.int64)  # the deterministic successor of each (cell, move)
    for m, (dr, dc) in enumerate(_MOVES):
        nr, nc = r + dr, c + dc
        ok = (nr >= 0) & (nr < rows) & (nc >= 0) & (nc < cols)
        ok[ok] = free[nr[ok], nc[ok]]
        nxt[:, m] = np.where(ok, nr * cols + nc, np.arange(S))
    row = np.arange(S * A).reshape(S, A)
    live = np.arange(S) != terminal  # the terminal's rows are replaced by a self-loop
    r_live = row[live].ravel()

    def csr(data: np.ndarray, i: np.ndarray, j: np.ndarray) -> sp.csr_array:
        return sp.csr_array((data, (i, j)), shape=(S * A, S))

    D = csr(np.ones(r_live.size), r_live, nxt[live].ravel())  # the intended move
    if slip == "stay":
        W = csr(np.ones(r_live.size), r_live, np.repeat(np.arange(S)[live], A))
    else:  # W[(s, a), s'] = sum_k slip[a, k] 1[nxt(s, k) = s'] (sums of quarters and halves: exact in any order)
        n_live = int(live.sum())
        W = csr(np.broadcast_to(_SLIPS[slip][None], (n_live, A, A)).ravel(), np.repeat(r_live, A),
                np.repeat(nxt[live][:, None, :], A, axis=1).ravel())
    # the same arithmetic as the dense (1 - eps2) D + eps2 W, entry by entry
    P = (1.0 - eps2) * D + eps2 * W + csr(np.ones(A), row[terminal], np.full(A, terminal))
    if float(S) * A * S <= SPARSE_MIN_ENTRIES:
        dense = P.toarray().reshape(S, A, S)
        dense.setflags(write=False)  # handed over: FiniteMDP keeps it without a copy
        return dense
    P.eliminate_zeros()
    return P


def gridworld(**settings: Any) -> Problem:
    """The paper's gridworld (keyword settings as in :class:`GridworldSettings`)."""
    return GridworldSettings(**settings).build()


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
        _check_int(nm, v, 1)
    sparsity = check_eps("sparsity", sparsity, 0.0, 1.0)
    P = _random_simplex(rng, (n_states, n_actions), n_states, sparsity)
    rho0 = _random_simplex(rng, (1,), n_states, sparsity)[0]
    return FiniteMDP(P, rho0, horizon, name="random")


def random_sparse_mdp(rng: np.random.Generator, n_states: int, n_actions: int, horizon: int, *,
                      successors: int = 10) -> FiniteMDP:
    """A random sparse MDP: each ``(s, a)`` moves to ``successors`` uniform random states (Dirichlet(1) weights).

    Transitions are CSR ``(S·A, S)`` (draws of the same successor are summed),
    built without a dense array; the start is uniform over the states.
    """
    for nm, v in (("n_states", n_states), ("n_actions", n_actions), ("horizon", horizon),
                  ("successors", successors)):
        _check_int(nm, v, 1)
    S, A, k = int(n_states), int(n_actions), int(successors)
    require("n_states", 3.0 * S * A * k * (FLOAT + 8), f"a sparse MDP of {S} x {A} x {k} transitions")
    rows = np.repeat(np.arange(S * A), k)
    cols = rng.integers(0, S, size=S * A * k)
    p = rng.dirichlet(np.ones(k), size=S * A).ravel()
    P = sp.csr_array((p, (rows, cols)), shape=(S * A, S))
    return FiniteMDP(P, np.full(S, 1.0 / S), horizon, name="random-sparse")


def random_policies(rng: np.random.Generator, mdp: FiniteMDP, n: int, *, sparsity: float = 0.0) -> np.ndarray:
    """``n`` random stochastic policies ``pi[n, s, a]`` (Dirichlet(1) rows, optional zeros)."""
    return _random_simplex(rng, (n, mdp.n_states), mdp.n_actions, check_eps("sparsity", sparsity, 0.0, 1.0))


# ------------------------------------------------------------------- files
_REQUIRED = ("horizon", "initial", "transitions", "policies")
_OPTIONAL = ("states", "actions", "name", "expert", "class", "modes", "mode_scope", "layout", "family")
#: Deepest nesting a JSON MDP document may have (transitions are 3 deep inside the top object).
MAX_JSON_DEPTH = 8


def _depth_ok(text: str) -> bool:
    """Whether brackets never nest deeper than :data:`MAX_JSON_DEPTH` (outside strings).

    Vectorised over the characters when the text has no backslash (then every quote opens or closes a
    string); the character loop otherwise.
    """
    if "\\" not in text:
        b = np.frombuffer(text.encode("utf-8", "surrogatepass"), dtype=np.uint8)
        marks = b[(b == ord('"')) | (b == ord("[")) | (b == ord("{")) | (b == ord("]")) | (b == ord("}"))]
        quote = marks == ord('"')
        outside = (np.cumsum(quote) % 2 == 0) & ~quote
        step = np.where(outside & ((marks == ord("[")) | (marks == ord("{"))), 1,
                        np.where(outside & ((marks == ord("]")) | (marks == ord("}"))), -1, 0))
        return marks.size == 0 or int(np.cumsum(step).max(initial=0)) <= MAX_JSON_DEPTH
    depth, in_str, esc = 0, False, False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def _read_json(source: str | Path) -> Any:
    path = Path(source)
    where = str(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise FdivError(f"mdp: cannot read {where}: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FdivError(f"mdp: {where} is not UTF-8 text (byte {e.start})") from None
    if not _depth_ok(text):
        raise FdivError(f"mdp: {where} nests deeper than {MAX_JSON_DEPTH} levels")
    try:
        return json.loads(text, parse_constant=lambda c: float(c))
    except json.JSONDecodeError as e:
        raise FdivError(f"mdp: malformed JSON in {where} at line {e.lineno} column {e.colno}: {e.msg}") from None
    except (RecursionError, ValueError) as e:
        raise FdivError(f"mdp: unreadable JSON in {where}: {e}") from None


def _numbers(x: Any, field_name: str, depth: int) -> Any:
    """Nested lists of JSON numbers exactly ``depth`` deep (no strings, booleans or nulls)."""
    if depth == 0:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise FdivError(f"{field_name}: must be a number, got {_json(x)}")
        return x
    if not isinstance(x, list):
        raise FdivError(f"{field_name}: must be a (non-ragged) array of numbers, got {type(x).__name__}")
    return [_numbers(v, field_name, depth - 1) for v in x]


def _label_list(x: Any, field_name: str) -> tuple[str, ...]:
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        raise FdivError(f"{field_name}: must be a list of strings, got {_json(x)}")
    return tuple(x)


def load_mdp_json(source: str | Path | Mapping[str, Any]) -> tuple[FiniteMDP, dict[str, np.ndarray]]:
    """Read the JSON MDP format: the MDP and its named policies.

    ``{"horizon": int, "initial": [S], "transitions": [S][A][S],
    "policies": {"name": [S][A], ...}}`` with optional ``"states"``,
    (``transitions`` also in the sparse form ``{"shape": [S, A, S], "entries":
    [[s, a, s_next, p], ...]}``: duplicates summed, every ``(s, a)`` row present),
    ``"actions"`` (label lists) and ``"name"``, and the problem keys that
    :func:`load_problem` reads (``expert``, ``class``, ``modes``,
    ``mode_scope``, ``layout``, ``family``).  Probabilities are JSON numbers
    (not strings or booleans), labels strings, the horizon an integer in
    ``[1, MAX_HORIZON]``.

    Args:
        source: a path, or an already parsed mapping.

    Raises:
        FdivError: unreadable or non-UTF-8 file, malformed or too deeply nested
            JSON, missing or unknown keys, or any invalid field; the message
            names the field and value.
    """
    mdp, policies, _ = _load_doc(source)
    return mdp, policies


def _load_doc(source: str | Path | Mapping[str, Any]) -> tuple[FiniteMDP, dict[str, np.ndarray], Mapping[str, Any]]:
    if isinstance(source, Mapping):
        doc: Any = source
        where = "mdp"
    else:
        where = str(source)
        doc = _read_json(source)
    if not isinstance(doc, Mapping):
        raise FdivError(f"mdp: the top level of {where} must be an object, got {_json(doc, 40)}")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise FdivError(f"mdp: missing key {missing[0]!r} in {where}")
    unknown = [k for k in doc if k not in _REQUIRED + _OPTIONAL]
    if unknown:
        raise FdivError(f"mdp: unknown key {unknown[0]!r} in {where} "
                        f"(allowed: {', '.join(_REQUIRED + _OPTIONAL)})")
    horizon = doc["horizon"]
    if isinstance(horizon, bool) or not isinstance(horizon, int):
        raise FdivError(f"horizon: must be an integer >= 1, got {_json(horizon)}")
    _check_int("horizon", horizon, 1, MAX_HORIZON)
    if "name" in doc and not isinstance(doc["name"], str):
        raise FdivError(f"name: must be a string, got {_json(doc['name'])}")
    states = _label_list(doc["states"], "states") if "states" in doc else ()
    actions = _label_list(doc["actions"], "actions") if "actions" in doc else ()
    trans = doc["transitions"]
    P = _sparse_json(trans) if isinstance(trans, Mapping) else _numbers(trans, "transitions", 3)
    mdp = FiniteMDP(P, _numbers(doc["initial"], "initial", 1), horizon,
                    states=states, actions=actions, name=doc.get("name", "mdp"))
    pols = doc["policies"]
    if not isinstance(pols, Mapping) or not pols:
        raise FdivError("policies: must be a non-empty object mapping names to [S][A] arrays")
    policies = {}
    for name, pi in pols.items():
        policies[str(name)] = check_distribution(_numbers(pi, f"policies.{name}", 2), f"policies.{name}",
                                                 shape=(mdp.n_states, mdp.n_actions))
    return mdp, policies, doc


#: Entries a sparse ``transitions`` object may list (each costs about 200 bytes parsed).
MAX_SPARSE_ENTRIES = 50_000_000


def _sparse_json(x: Mapping[str, Any]) -> sp.csr_array:
    """The sparse JSON form ``{"shape": [S, A, S], "entries": [[s, a, s_next, p], ...]}`` as CSR ``(S·A, S)``.

    Duplicate ``(s, a, s_next)`` entries are summed; every ``(s, a)`` row must be
    present (and sum to one, as in the dense form: :class:`FiniteMDP` checks).
    """
    keys = sorted(x)
    if keys != ["entries", "shape"]:
        raise FdivError(f"transitions: a sparse form has exactly the keys 'shape' and 'entries', got {_json(keys)}")
    shape = x["shape"]
    if (not isinstance(shape, list) or len(shape) != 3
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in shape)):
        raise FdivError(f"transitions.shape: must be [S, A, S] with positive integers, got {_json(shape)}")
    S, A, S2 = shape
    if S2 != S:
        raise FdivError(f"transitions.shape: the next-state size must equal the state count, got {_json(shape)}")
    entries = x["entries"]
    if not isinstance(entries, list) or not entries:
        raise FdivError(f"transitions.entries: must be a non-empty list of [s, a, s_next, p], got {_json(entries)}")
    if len(entries) > MAX_SPARSE_ENTRIES:
        raise FdivError(f"transitions.entries: {len(entries)} entries exceed the limit {MAX_SPARSE_ENTRIES}")
    require("transitions", 64.0 * len(entries) + 16.0 * S * A, f"{len(entries)} sparse transition entries")
    arr = _entries_fast(entries, (S, A, S))
    if arr is not None:
        idx = arr[:, :3].astype(np.int64)
        return sp.csr_array((arr[:, 3], (idx[:, 0] * A + idx[:, 1], idx[:, 2])), shape=(S * A, S))
    limits = (S, A, S)  # something is wrong: find the first bad entry, entry by entry, for the message
    for k, e in enumerate(entries):
        if not isinstance(e, list) or len(e) != 4:
            raise FdivError(f"transitions.entries[{k}]: must be [s, a, s_next, p], got {_json(e)}")
        for j in range(3):
            v = e[j]
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < limits[j]:
                name = ("s", "a", "s_next")[j]
                raise FdivError(f"transitions.entries[{k}]: {name} must be an integer in [0, {limits[j] - 1}], "
                                f"got {_json(v)}")
        p = e[3]
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not math.isfinite(p) or p < 0:
            raise FdivError(f"transitions.entries[{k}]: p must be a finite number >= 0, got {_json(p)}")
    arr = np.array(entries, dtype=float)
    idx = arr[:, :3].astype(np.int64)
    return sp.csr_array((arr[:, 3], (idx[:, 0] * A + idx[:, 1], idx[:, 2])), shape=(S * A, S))


def _entries_fast(entries: list, limits: tuple[int, int, int]) -> np.ndarray | None:
    """``entries`` as an (n, 4) float array when every entry is valid (checked without a Python loop per
    entry); ``None`` when any is not (the caller then finds it, entry by entry)."""
    if set(map(type, entries)) != {list} or set(map(len, entries)) != {4}:
        return None
    cols = list(zip(*entries))
    if any(set(map(type, cols[j])) != {int} for j in range(3)) or not set(map(type, cols[3])) <= {int, float}:
        return None
    arr = np.fromiter(itertools.chain.from_iterable(entries), dtype=float, count=4 * len(entries)).reshape(-1, 4)
    idx, p = arr[:, :3], arr[:, 3]
    if np.any(idx < 0) or np.any(idx >= np.array(limits)) or not np.all(np.isfinite(p)) or np.any(p < 0):
        return None
    return arr


def _transitions_json(mdp: FiniteMDP) -> Any:
    """Dense ``[S][A][S]`` for a dense MDP; the sparse form (entries sorted by s, a, s_next) for a sparse one."""
    if not mdp.sparse:
        return mdp.P.tolist()
    s, a, t, p = mdp.edges()
    return {"shape": [mdp.n_states, mdp.n_actions, mdp.n_states],
            "entries": [[int(i), int(j), int(k), float(v)] for i, j, k, v in zip(s, a, t, p)]}


def mdp_to_json(mdp: FiniteMDP, policies: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The JSON MDP document for ``mdp`` and named policies (inverse of :func:`load_mdp_json`).

    Transitions are written in the form the MDP stores them: dense ``[S][A][S]``
    or the sparse ``{"shape", "entries"}`` form.
    """
    return {
        "name": mdp.name,
        "horizon": mdp.horizon,
        "states": list(mdp.states),
        "actions": list(mdp.actions),
        "initial": mdp.rho0.tolist(),
        "transitions": _transitions_json(mdp),
        "policies": {k: np.asarray(v, dtype=float).tolist() for k, v in policies.items()},
    }


def _state_index(mdp: FiniteMDP, x: Any, field_name: str) -> int:
    """A state given as an index or a label."""
    if isinstance(x, str) and x in mdp.states:
        return mdp.states.index(x)
    if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < mdp.n_states:
        raise FdivError(f"{field_name}: must be a state index in [0, {mdp.n_states - 1}] or a state label, got {_json(x)}")
    return x


def _pairs_mask(mdp: FiniteMDP, pairs: Any, field_name: str) -> np.ndarray:
    """``mask[s, a]`` from a list of ``[s, a]`` pairs (indices or labels)."""
    if not isinstance(pairs, list) or not pairs:
        raise FdivError(f"{field_name}: must be a non-empty list of [state, action] pairs, got {_json(pairs)}")
    mask = np.zeros((mdp.n_states, mdp.n_actions), dtype=bool)
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2:
            raise FdivError(f"{field_name}: each entry must be a [state, action] pair, got {_json(pair)}")
        s = _state_index(mdp, pair[0], field_name)
        a = pair[1]
        if isinstance(a, str) and a in mdp.actions:
            a = mdp.actions.index(a)
        if isinstance(a, bool) or not isinstance(a, int) or not 0 <= a < mdp.n_actions:
            raise FdivError(f"{field_name}: action {pair[1]!r} lies outside the MDP's {mdp.n_actions} actions"[:200])
        mask[s, a] = True
    return mask


def _object(doc: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    x = doc[key]
    if not isinstance(x, Mapping):
        raise FdivError(f"{key}: must be an object, got {_json(x)}")
    for k in x:
        if k not in allowed:
            raise FdivError(f"{key}: unknown key {k!r} (allowed: {', '.join(allowed)})")
    return x


@dataclass(frozen=True)
class FileSettings(Settings):
    """A problem from a JSON MDP file (:func:`load_problem`).

    Attributes:
        path: the file.
        noise, eps: override the file's ``class`` noise model and level.
    """

    kind: ClassVar[str] = "file"
    path: str = ""
    noise: str | None = None
    eps: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.path, (str, Path)) or not str(self.path):
            raise FdivError(f"mdp: must name a JSON file, got {self.path!r}")
        object.__setattr__(self, "path", str(self.path))
        if self.noise is not None:
            object.__setattr__(self, "noise", get_noise(self.noise).name)
        if self.eps is not None:
            object.__setattr__(self, "eps", check_eps("eps", self.eps))

    def build(self) -> Problem:
        """The file's MDP, expert, class, modes, layout and family."""
        return load_problem(self.path, noise=self.noise, eps=self.eps, settings=self)


def load_problem(source: str | Path | Mapping[str, Any], *, noise: str | None = None, eps: float | None = None,
                 settings: Settings | None = None) -> Problem:
    """A whole :class:`Problem` from the JSON MDP format.

    Beyond :func:`load_mdp_json`'s keys:

    * ``"expert"``: the name of the expert's policy (default ``"expert"``);
    * ``"class"``: ``{"kind": "deterministic", "noise": M, "eps": E, "fixed":
      [s, ...]}`` (one action per state executed under control noise; the
      default, with noise ``uniform`` and ``eps`` 0; ``fixed`` states keep the
      expert's distribution as their only option) or ``{"kind": "listed"}``
      (the file's policies other than the expert; over a single state this is
      a product class, as the bandit's {A, B, M}).  ``noise`` / ``eps`` here
      override the file's.  Policies in a file are executed distributions; the
      class's noise applies to the class's own choices only;
    * ``"modes"``: ``{"name": [[s, a], ...], ...}`` (indices or labels) and
      optionally ``"mode_scope"``: ``[[s, a], ...]`` (default: every action at
      the states the modes mention); see :class:`~tabular_fdiv.problem.Modes`;
    * ``"layout"``: ``{"rows", "cols", "start", "marks": [[s, letter], ...],
      "centre"}`` for arrow displays;
    * ``"family"``: ``{"kind": "softmax"}`` (the default) or ``{"kind":
      "cosine_softmax", "offsets": [S][A], "free": [s, ...], "sharpness": k,
      "noise": M, "eps": E}`` (see :mod:`tabular_fdiv.parametric`).
    """
    from .parametric import CosineSoftmax

    mdp, policies, doc = _load_doc(source)
    settings = settings if settings is not None else FileSettings(str(source) if not isinstance(source, Mapping) else "-")
    expert_name = doc.get("expert", "expert")
    if not isinstance(expert_name, str):
        raise FdivError(f"expert: must name a policy of the file, got {_json(expert_name)}")
    if expert_name not in policies:
        raise FdivError(f"expert: unknown policy {expert_name!r} (in the file: {', '.join(list(policies)[:20])})")
    expert = policies[expert_name]
    spec_doc = _object(doc, "class", ("kind", "noise", "eps", "fixed")) if "class" in doc else {}
    kind = spec_doc.get("kind", "deterministic")
    if not isinstance(kind, str):
        raise FdivError(f"class.kind: must be a string, got {_json(kind)}")
    file_noise = spec_doc.get("noise", "uniform")
    if not isinstance(file_noise, str):
        raise FdivError(f"class.noise: must be a string, got {_json(file_noise)}")
    file_eps = spec_doc.get("eps", 0.0)
    if isinstance(file_eps, bool) or not isinstance(file_eps, (int, float)):
        raise FdivError(f"class.eps: must be a number in [0, 1], got {_json(file_eps)}")
    spec = ClassSpec(kind, noise if noise is not None else file_noise, eps if eps is not None else file_eps)
    layout = None
    if "layout" in doc:
        ld = _object(doc, "layout", ("rows", "cols", "start", "marks", "centre"))
        for k in ("rows", "cols"):
            if k not in ld:
                raise FdivError(f"layout.{k}: missing")
        rows = _check_int("layout.rows", ld["rows"], 1)
        cols = _check_int("layout.cols", ld["cols"], 1)
        if rows * cols > mdp.n_states:
            raise FdivError(f"layout: {rows}x{cols} cells exceed the MDP's {mdp.n_states} states")
        marks = {}
        for m in ld.get("marks", []):
            if not isinstance(m, list) or len(m) != 2 or not isinstance(m[1], str):
                raise FdivError(f"layout.marks: each entry must be [state, letter], got {_json(m)}")
            marks[_state_index(mdp, m[0], "layout.marks")] = m[1]
        start = None if ld.get("start") is None else _state_index(mdp, ld["start"], "layout.start")
        centre = None if ld.get("centre") is None else _state_index(mdp, ld["centre"], "layout.centre")
        layout = GridLayout(rows, cols, start=start, marks=marks, centre=centre)
    if spec.kind == "listed":
        names = tuple(k for k in policies if k != expert_name)
        if not names:
            raise FdivError("class: a listed class needs policies other than the expert in the file")
        if "fixed" in spec_doc:
            raise FdivError("class.fixed: applies to a deterministic class only")
        stacked = np.stack([policies[k] for k in names])
        # over one state a list is a product class (one option per state): searchable like the others
        policy_class: ProductClass | PolicySet = (ProductClass((stacked[:, 0],), (names,)) if mdp.n_states == 1
                                                  else PolicySet(stacked, names))
    else:
        fixed_list = spec_doc.get("fixed", [])
        if not isinstance(fixed_list, list):
            raise FdivError(f"class.fixed: must be a list of states, got {_json(fixed_list)}")
        fixed = {}
        for s in fixed_list:
            i = _state_index(mdp, s, "class.fixed")
            fixed[i] = (expert[i], layout.marks.get(i, "*") if layout else "*")
        policy_class = deterministic_class(mdp, spec, fixed=fixed, layout=layout)
    modes = None
    if "modes" in doc:
        md = doc["modes"]
        if not isinstance(md, Mapping) or not md:
            raise FdivError(f"modes: must be a non-empty object mapping names to [state, action] pairs, got {_json(md)}")
        masks = np.stack([_pairs_mask(mdp, v, f"modes.{k}") for k, v in md.items()])
        scope = _pairs_mask(mdp, doc["mode_scope"], "mode_scope") if "mode_scope" in doc else None
        modes = Modes(tuple(md), masks, scope)
    elif "mode_scope" in doc:
        raise FdivError("mode_scope: needs modes")
    family_factory, family_options = None, ()
    if "family" in doc:
        fd = _object(doc, "family", ("kind", "offsets", "free", "sharpness", "noise", "eps"))
        fkind = fd.get("kind", "softmax")
        if fkind == "cosine_softmax":
            offsets = np.asarray(_numbers(fd.get("offsets"), "family.offsets", 2), dtype=float)
            if offsets.shape != (mdp.n_states, mdp.n_actions) or not np.all(np.isfinite(offsets)):
                raise FdivError(f"family.offsets: expected finite [S][A] = {(mdp.n_states, mdp.n_actions)}, "
                                f"got {offsets.shape}")
            free = np.array([_state_index(mdp, s, "family.free") for s in fd.get("free", [])], dtype=int)
            if free.size == 0:
                raise FdivError("family.free: needs at least one state")
            sharp = fd.get("sharpness", 2.5)
            if isinstance(sharp, bool) or not isinstance(sharp, (int, float)) or not math.isfinite(sharp):
                raise FdivError(f"family.sharpness: must be a number, got {_json(sharp)}")
            fnoise = get_noise(fd.get("noise", spec.noise)).name
            feps = check_eps("family.eps", fd.get("eps", spec.eps))
            fam = CosineSoftmax(offsets, free, np.array(expert), float(sharp), fnoise, feps)
            family_factory = lambda: fam  # noqa: E731
        elif fkind != "softmax":
            raise FdivError(f"family.kind: unknown kind {fkind!r} (known: softmax, cosine_softmax)")
    return Problem(mdp, expert, policy_class, settings, spec, family_factory=family_factory,
                   family_options=family_options, modes=modes, layout=layout, named_policies=policies)


def problem_to_json(problem: Problem) -> dict[str, Any]:
    """The JSON document of a whole problem; :func:`load_problem` reads it back to the same problem.

    Policies: the expert (named ``expert``), and for a deterministic class a
    ``uniform`` policy, for a listed class exactly the class's policies.  The
    class spec (with its single-option states as ``fixed``), the modes, the
    layout and a cosine-softmax family are written where the problem has them.
    """
    mdp, pc = problem.mdp, problem.policy_class
    n_listed = 2 if isinstance(pc, ProductClass) else 1 + pc.size
    entries = 4.0 * mdp.nnz if mdp.sparse else float(mdp.n_states) * mdp.n_actions * mdp.n_states
    require("export", (entries + float(mdp.n_states) * mdp.n_actions * n_listed) * PY_FLOAT,
            f"the JSON document of {mdp.n_states} states and {mdp.n_actions} actions")
    spec = problem.class_spec or ClassSpec("listed")
    if isinstance(pc, ProductClass) and spec.kind == "deterministic":
        policies = {"expert": problem.expert,
                    "uniform": np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)}
        cls = spec.to_dict() | {"fixed": [s for s, k in enumerate(pc.sizes) if k == 1]}
    else:
        listed = problem.policies
        if "expert" in listed.names:
            raise FdivError("export: a listed class may not contain a policy named 'expert'")
        policies = {"expert": problem.expert} | {n: listed.pi[i] for i, n in enumerate(listed.names)}
        cls = spec.to_dict() | {"kind": "listed"}
    doc = mdp_to_json(mdp, policies) | {"expert": "expert", "class": cls}
    if problem.modes is not None:
        doc |= problem.modes.to_dict()
    if problem.layout is not None:
        lay = problem.layout.to_dict()
        doc["layout"] = {k: v for k, v in lay.items() if v is not None}
    fam = problem.family() if problem.family_factory is not None else None
    from .parametric import CosineSoftmax

    if isinstance(fam, CosineSoftmax):
        doc["family"] = {"kind": "cosine_softmax", "offsets": fam.offsets.tolist(), "free": fam.free.tolist(),
                         "sharpness": fam.sharpness, "noise": fam.noise, "eps": fam.eps}
    return doc


# -------------------------------------------------------------- registry
#: The named environment factories (gymnasium ids are the others).
ENVIRONMENTS: dict[str, type[Settings]] = {"bandit": BanditSettings, "gridworld": GridworldSettings}


def make_problem(env: str | None = None, *, mdp: str | Path | None = None, **options: Any) -> Problem:
    """Build a problem by name: ``bandit``, ``gridworld``, a gymnasium toy-text id, or a JSON file.

    Args:
        env: an environment name or a gymnasium id (exclusive with ``mdp``).
        mdp: a JSON MDP file (exclusive with ``env``).
        options: the factory's settings (``None`` values are dropped: the
            factory's defaults apply); an option the factory does not take is
            refused, naming it.
    """
    given = {k: v for k, v in options.items() if v is not None}
    if (env is None) == (mdp is None):
        raise FdivError("env: give exactly one of --env NAME and --mdp FILE")
    if mdp is not None:
        cls: type[Settings] = FileSettings
        given["path"] = str(mdp)
    else:
        key = str(env).strip()
        if key.lower() in ENVIRONMENTS:
            cls = ENVIRONMENTS[key.lower()]
        else:
            from .toytext import GymSettings, parse_env_args

            cls = GymSettings
            given["env"] = key
            args = given.get("env_args")
            if isinstance(args, (list, tuple)) and all(isinstance(a, str) for a in args):
                given["env_args"] = parse_env_args(args)
    allowed = cls.option_names()
    for k in given:
        if k not in allowed:
            shown = [o for o in allowed if o not in ("path", "env")]
            raise FdivError(f"{k}: does not apply to {cls.kind} problems (their options: {', '.join(shown)})")
    return cls(**given).build()
