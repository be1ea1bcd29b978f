"""The paper's gridworld (and any rows x cols grid with obstacles) as a problem factory."""


from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any, ClassVar

from ..errors import FdivError
from ..noise import NOISE_MODELS, get_noise
from ..resources import FLOAT, require
from .record import MAX_HORIZON, Settings, check_eps, check_json_int, option

if TYPE_CHECKING:  # numpy, scipy and the core load when a grid is built (fdiv --help reads the options only)
    import numpy as np

    from .record import Problem

#: Gridworld action labels, in index order.
GRID_ACTIONS = ("up", "right", "down", "left")
_MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))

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
        raise FdivError(f"{name}: must be a (row, col) pair (got {cell!r})") from None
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
    eps: float = option(0.14, type=float, help="Control noise of the policies, expert included (eps1), in [0, 1].")
    eps2: float = option(0.15, type=float, help="Gridworld transition noise, in [0, 1].")
    horizon: int = option(6, type=int, help="Horizon T, the number of moves (gridworld default 6; gymnasium: "
                                           "required).")
    noise: str = option("uniform", help="Control-noise model.", choices=lambda: tuple(NOISE_MODELS))
    transition_noise: str = option("random", help="Gridworld slip model.", choices=tuple(TRANSITION_NOISE))
    start: Any = option(None, help="Gridworld start cell 'row,col'.")
    terminal: Any = option(None, help="Gridworld terminal cell 'row,col'.")
    centre: Any = option(None, help="Gridworld centre cell 'row,col' (the one the expert avoids).")
    expert_centre_action: str = option("up", help="Gridworld: the expert's action at the centre.",
                                       choices=GRID_ACTIONS)
    rows: int = option(3, type=int, help="Gridworld rows (>= 2).")
    cols: int = option(3, type=int, help="Gridworld columns (>= 2).")
    obstacles: Any = option((), flag="--obstacle", multiple=True,
                            help="Gridworld obstacle cell 'row,col' (repeatable).")

    def __post_init__(self) -> None:
        put = partial(object.__setattr__, self)
        put("eps", check_eps("eps", self.eps))
        put("eps2", check_eps("eps2", self.eps2))
        put("horizon", check_json_int("horizon", self.horizon, 1, MAX_HORIZON))
        put("noise", get_noise(self.noise).name)
        if self.transition_noise not in TRANSITION_NOISE:
            raise FdivError(f"transition_noise: unknown model {self.transition_noise!r} "
                            f"(known: {', '.join(TRANSITION_NOISE)})")
        if self.expert_centre_action not in GRID_ACTIONS:
            raise FdivError(f"expert_centre_action: unknown action {self.expert_centre_action!r} "
                            f"(known: {', '.join(GRID_ACTIONS)})")
        rows = check_json_int("rows", self.rows, 2, 4096)
        cols = check_json_int("cols", self.cols, 2, 4096)
        mid = (cols - 1) // 2
        start = _parse_cell((rows - 1, mid) if self.start is None else self.start, rows, cols, "start")
        terminal = _parse_cell((0, mid) if self.terminal is None else self.terminal, rows, cols, "terminal")
        centre = _parse_cell(((rows - 1) // 2, mid) if self.centre is None else self.centre, rows, cols, "centre")
        if isinstance(self.obstacles, (str, bytes)):
            raise FdivError(f"obstacles: must be a list of cells (got {self.obstacles!r})")
        blocked = tuple(sorted({_parse_cell(o, rows, cols, "obstacles") for o in self.obstacles}))
        if start in blocked or terminal in blocked:
            raise FdivError(f"obstacles: must not cover the start or the terminal (got {list(self.obstacles)!r})")
        if start == terminal:
            raise FdivError(f"terminal: must differ from start (got {self.terminal!r})")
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
        import numpy as np

        from ..mdp import FiniteMDP
        from ..parametric import gridworld_family
        from .record import ClassSpec, GridLayout, Modes, Problem, deterministic_class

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
_SLIPS = {"random": ((.25, .25, .25, .25),) * 4,
          "perpendicular": ((0, .5, 0, .5), (.5, 0, .5, 0), (0, .5, 0, .5), (.5, 0, .5, 0))}


def _grid_transitions(rows: int, cols: int, blocked: set, terminal: int, slip: str, eps2: float) -> Any:
    """The gridworld's ``P``: dense ``(S, A, S)`` while small, else a sparse ``(S·A, S)`` CSR (at most 5 successors).

    A move into a wall or an obstacle stays; with probability ``eps2`` the move
    slips (``random``: a uniform move, ``perpendicular``: a perpendicular one,
    ``stay``: no move); the terminal absorbs.  Built from the (S, A) table of
    deterministic successors, without a Python loop over cells.
    """
    import numpy as np

    from ..mdp import SPARSE_MIN_ENTRIES

    S, A = rows * cols, 4
    small = float(S) * A * S <= SPARSE_MIN_ENTRIES  # built dense: no scipy.sparse (about 0.1 s of a command)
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

    def csr(data: np.ndarray, i: np.ndarray, j: np.ndarray) -> Any:
        if small:  # duplicates summed as the CSR sums them (quarters and halves: exact in any order)
            out = np.zeros((S * A, S))
            np.add.at(out, (i, j), data)
            return out
        import scipy.sparse as sp

        return sp.csr_array((data, (i, j)), shape=(S * A, S))

    D = csr(np.ones(r_live.size), r_live, nxt[live].ravel())  # the intended move
    if slip == "stay":
        W = csr(np.ones(r_live.size), r_live, np.repeat(np.arange(S)[live], A))
    else:  # W[(s, a), s'] = sum_k slip[a, k] 1[nxt(s, k) = s'] (sums of quarters and halves: exact in any order)
        n_live = int(live.sum())
        slips = np.asarray(_SLIPS[slip], dtype=float)
        W = csr(np.broadcast_to(slips[None], (n_live, A, A)).ravel(), np.repeat(r_live, A),
                np.repeat(nxt[live][:, None, :], A, axis=1).ravel())
    # the same arithmetic as the dense (1 - eps2) D + eps2 W, entry by entry
    P = (1.0 - eps2) * D + eps2 * W + csr(np.ones(A), row[terminal], np.full(A, terminal))
    if small:
        dense = P.reshape(S, A, S)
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
    import numpy as np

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


