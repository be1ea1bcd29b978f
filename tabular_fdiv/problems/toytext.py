"""Gymnasium toy-text environments as imitation problems.

:class:`GymSettings` turns a gymnasium toy-text id (``FrozenLake-v1``,
``FrozenLake8x8-v1``, ``CliffWalking-v1``, ``CliffWalkingSlippery-v1``,
``Taxi-v4``, or any environment whose ``env.unwrapped`` carries a model table
``P[s][a] = [(prob, next_state, reward, terminated), ...]`` and an
``initial_state_distrib``) into a :class:`~tabular_fdiv.problems.record.Problem`: the
finite MDP read from the model table, an expert (discounted-optimal under the
environment's reward, or uniform) executed under control noise, the
deterministic policy class under the same noise, and a grid layout where the
environment is a grid.  Gymnasium is imported only when a problem is built,
never by ``import tabular_fdiv.problems.toytext``.  The model table is read
by :mod:`tabular_fdiv.problems.model_table` (:func:`toytext_mdp`, re-exported
here), with the terminal handling below.

Terminal handling
-----------------
The paper's MDPs run for exactly ``T`` steps, so an episode that gymnasium
ends (a transition flagged ``terminated``) continues here in an *absorbing*
state: every action loops back to it, with reward 0 and value 0.  Which
state absorbs is decided per next state ``x`` of a terminating transition:

* if ``x`` is entered *only* by terminating transitions and has no initial
  mass, ``x`` itself is made absorbing (its own rows of the model table are
  never used by the real environment before it terminates).  Transitions of
  positive probability count; a non-terminating transition *from* a state
  that is itself made absorbing does not count (it never happens in the real
  environment), and the rule is applied until nothing changes.  FrozenLake's
  holes and goal and CliffWalking's goal are of this kind.
* otherwise (``x`` is also entered by a non-terminating transition, or has
  initial mass) an absorbing *copy* of ``x`` is added, with index ``S + j``
  (copies in increasing order of ``x``) and label ``"<label of x>*"``; the
  terminating transitions into ``x`` are routed to the copy and the original
  keeps its own dynamics.  Taxi's four delivered states are of this kind.

So a rollout of the real environment maps onto the MDP as: the observation,
until a step reports ``terminated``; from then on the absorbing state of the
observation it terminated in (its copy where one exists), for the rest of the
horizon.  Truncation (gymnasium's time limit) plays no part: the horizon is
``T``.

The expected reward ``R[s, a] = sum prob * reward`` is read along (0 at the
absorbing states) for the optimal expert; the MDP itself carries no reward.

Labels and layout
-----------------
Actions: FrozenLake ``left, down, right, up``; CliffWalking ``up, right,
down, left``; Taxi ``south, north, east, west, pickup, dropoff``; others
``0, 1, ...``.  States: ``"r,c"`` on FrozenLake (its ``desc``) and
CliffWalking (4 x 12); ``"taxi_row,taxi_col,passenger,destination"`` on Taxi
(``decode``); others ``"0", "1", ...``; absorbing copies add ``*``.
FrozenLake and CliffWalking get a :class:`~tabular_fdiv.problems.record.GridLayout`
(start: the one state with initial mass; marks: holes ``H`` and goal ``G``,
or cliff cells ``C`` and goal ``G``); other environments none.  The class
gives every absorbing state the single option ``*`` (uniform: every action
has the same effect there), so FrozenLake 4x4 has ``4 ** 11`` policies.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from .. import inputs
from ..errors import FdivError
from ..noise import NOISE_MODELS, get_noise
from .record import MAX_HORIZON, Settings, check_eps, option

if TYPE_CHECKING:  # numpy, scipy and the model table load when an environment is built (fdiv --help: options only)
    import numpy as np

    from .record import Problem

__all__ = [
    "GymSettings",
    "parse_env_args",
    "toytext_mdp",  # noqa: F822 - resolved by the module __getattr__ (the model table loads numpy)
    "optimal_q",
    "EXPERTS",
    "TOYTEXT_IDS",
    "MAX_HORIZON",
    "TIE_TOL",
    "VI_TOL",
    "VI_MAX_ITER",
]

#: The expert kinds: discounted-optimal under the env's reward, or uniform.
EXPERTS = ("optimal", "uniform")
#: The toy-text ids named in error messages (any env with a model table works).
TOYTEXT_IDS = ("FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1", "CliffWalkingSlippery-v1", "Taxi-v4")
#: Actions within this of the best ``Q*`` are ties (the expert mixes them uniformly).
TIE_TOL = 1e-9
#: Value iteration stops when the sup-norm change is below this (times ``max(1, max |V|)``).
VI_TOL = 1e-12
#: Value iteration gives up (with an error) after this many sweeps.
VI_MAX_ITER = 100_000

_GYM_MISSING = "env: gymnasium is not installed; pip install 'tabular-fdiv[gym]' (in a checkout: pip install '.[gym]')"
_UNKNOWN = ("env: unknown environment {id!r}{why} (known: bandit, gridworld, and gymnasium toy-text ids such as "
            + ", ".join(TOYTEXT_IDS) + ")")

def __getattr__(name: str) -> Any:
    """``toytext_mdp``, :mod:`.model_table`'s, re-exported on first use (the model table imports numpy and scipy)."""
    if name == "toytext_mdp":
        from .model_table import toytext_mdp

        return toytext_mdp
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ------------------------------------------------------------------ settings
@dataclass(frozen=True)
class GymSettings(Settings):
    """A gymnasium toy-text environment as an imitation problem.

    Attributes:
        env: the gymnasium id, e.g. ``FrozenLake-v1``.
        horizon: ``T``, an integer in ``[1, 10**6]`` (required).
        env_args: keyword arguments for ``gymnasium.make``, typed
            (:func:`parse_env_args` makes them from ``key=value`` strings).
        noise: the control-noise model of the class and the expert.
        eps: its level, in [0, 1].
        expert: ``optimal`` (uniform over the discounted-optimal actions,
            executed under the noise) or ``uniform``.
        gamma: the discount of the optimal expert, in (0, 1).
    """

    kind: ClassVar[str] = "gym"

    env: str
    horizon: int | None = option(None, type=int, help="Horizon T (gymnasium: required).")
    env_args: tuple[tuple[str, Any], ...] = option(
        (), flag="--env-arg", multiple=True,
        help="Gymnasium: key=value passed to gymnasium.make (repeatable), e.g. is_slippery=false, map_name=8x8; "
             "a boolean keyword takes true or false only.")
    noise: str = option("uniform", help="Control-noise model of the class and the expert.",
                        choices=lambda: tuple(NOISE_MODELS))
    eps: float = option(0.1, type=float, help="Control noise of the class and the expert, in [0, 1].")
    expert: str = option("optimal", choices=EXPERTS,
                         help="Gymnasium expert kind: optimal (uniform over the actions optimal under the "
                              "discounted reward) or uniform.")
    gamma: float = option(0.99, type=float, help="Gymnasium: discount of the optimal expert, in (0, 1).")

    def __post_init__(self) -> None:
        from .model_table import check_horizon

        if not isinstance(self.env, str) or not self.env.strip():
            raise FdivError(f"env: must be a gymnasium id such as FrozenLake-v1 (got {self.env!r})")
        object.__setattr__(self, "env", self.env.strip())
        _check_registered(self.env)
        object.__setattr__(self, "horizon", check_horizon(self.horizon))
        object.__setattr__(self, "env_args", _typed_env_args(self.env, _check_env_args(self.env_args)))
        object.__setattr__(self, "noise", get_noise(self.noise).name)
        object.__setattr__(self, "eps", check_eps("eps", self.eps))
        if not isinstance(self.expert, str) or self.expert.strip().lower() not in EXPERTS:
            raise FdivError(f"expert: must be one of {', '.join(EXPERTS)} (got {self.expert!r})")
        object.__setattr__(self, "expert", self.expert.strip().lower())
        object.__setattr__(self, "gamma", _check_gamma(self.gamma))

    def build(self) -> Problem:
        """Make the environment, read its model table, and build the problem."""
        import numpy as np

        from .model_table import TableError, grid_layout, toytext_mdp
        from .record import ClassSpec, Problem, deterministic_class

        assert self.horizon is not None  # checked on construction (required)
        env = _make(self.env, self.env_args)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    mdp, R, absorbing = toytext_mdp(env, self.horizon)
                except TableError as e:
                    if self.env_args:
                        raise FdivError(f"env-arg: {_show_args(self.env_args)} not accepted by {self.env}: "
                                        f"{e.reason}") from None
                    raise
                layout = grid_layout(env.unwrapped, mdp)
        finally:
            _close(env)
        S, A = mdp.n_states, mdp.n_actions
        uniform = np.full(A, 1.0 / A)
        if self.expert == "optimal":
            Q = optimal_q(mdp.transitions if mdp.sparse else mdp.P, R, self.gamma)
            ties = Q >= Q.max(axis=1, keepdims=True) - TIE_TOL
            chosen = ties / ties.sum(axis=1, keepdims=True)
            expert = get_noise(self.noise)(chosen, self.eps)
        else:
            expert = np.tile(uniform, (S, 1))
        expert[absorbing] = uniform
        spec = ClassSpec("deterministic", self.noise, self.eps)
        marks = {} if layout is None else layout.marks
        fixed = {int(s): (uniform, marks.get(int(s), "*")) for s in np.flatnonzero(absorbing)}
        policy_class = deterministic_class(mdp, spec, fixed=fixed, layout=layout)
        return Problem(mdp, expert, policy_class, settings=self, class_spec=spec, layout=layout)


def parse_env_args(items: Sequence[str]) -> tuple[tuple[str, Any], ...]:
    """``key=value`` strings as typed keyword arguments for ``gymnasium.make``.

    A value ``true`` / ``false`` (any case) is a bool, an integer literal an
    int, a decimal or scientific literal a float, anything else the string
    itself (``nan`` and ``inf`` stay strings).

    Raises:
        FdivError: an item without ``=``, with an empty or non-identifier key,
            or a key given twice.
    """
    if isinstance(items, str):
        items = [items]
    out: list[tuple[str, Any]] = []
    seen: set[str] = set()
    for item in items:
        if not isinstance(item, str):
            raise FdivError(f"env-arg: expected key=value (got {item!r})")
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep:
            raise FdivError(f"env-arg: expected key=value (got {item!r})")
        if not key:
            raise FdivError(f"env-arg: empty key in {item!r}")
        if not key.isidentifier():
            raise FdivError(f"env-arg: key must be a Python identifier, got {key!r} in {item!r}")
        if key in seen:
            raise FdivError(f"env-arg: duplicate key {key!r} in {item!r}")
        seen.add(key)
        out.append((key, _parse_value(raw.strip())))
    return tuple(out)


_INT = re.compile(r"[+-]?\d+")
_FLOAT = re.compile(r"[+-]?(\d+\.\d*|\.\d+|\d+)([eE][+-]?\d+)?")


def _parse_value(raw: str) -> Any:
    if raw in ("true", "false"):  # exactly these spellings: ``TRUE`` stays text, refused by a boolean keyword
        return raw == "true"
    if _INT.fullmatch(raw):
        return int(raw)
    if _FLOAT.fullmatch(raw):
        return float(raw)
    return raw


def _check_gamma(gamma: object) -> float:
    return inputs.number("gamma", gamma, lo=0.0, hi=1.0, lo_open=True, hi_open=True)


def _check_env_args(env_args: object) -> tuple[tuple[str, Any], ...]:
    if isinstance(env_args, Mapping):
        env_args = tuple(env_args.items())
    if isinstance(env_args, (str, bytes)) or not isinstance(env_args, Sequence):
        raise FdivError(f"env-arg: expected (key, value) pairs (got {env_args!r})")
    out: list[tuple[str, Any]] = []
    seen: set[str] = set()
    for pair in env_args:
        if isinstance(pair, (str, bytes)) or not isinstance(pair, Sequence) or len(pair) != 2:
            raise FdivError(f"env-arg: expected a (key, value) pair (got {pair!r})")
        key, value = pair
        if not isinstance(key, str) or not key.isidentifier():
            raise FdivError(f"env-arg: key must be a Python identifier (got {key!r})")
        if key in seen:
            raise FdivError(f"env-arg: duplicate key {key!r}")
        if key == "render_mode":
            raise FdivError(f"env-arg: render_mode={value} not accepted (the model table is read, nothing is rendered)")
        seen.add(key)
        out.append((key, value))
    return tuple(out)


_DECLARED = {"bool": bool, "float": float, "int": int, bool: bool, float: float, int: int}


def _declared_types(env_id: str) -> dict[str, type]:
    """The keywords of the environment's constructor declared (annotation or default) bool, int or float."""
    import importlib
    import inspect

    gym = _gymnasium()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ep = gym.spec(env_id).entry_point
            if isinstance(ep, str):
                module, _, name = ep.partition(":")
                ep = getattr(importlib.import_module(module), name)
            params = inspect.signature(ep).parameters
    except Exception:  # no spec or no signature to read: the constructor checks for itself
        return {}
    out: dict[str, type] = {}
    for name, p in params.items():
        t = _DECLARED.get(p.annotation) if isinstance(p.annotation, (str, type)) else None
        if t is None and p.default is not inspect.Parameter.empty and type(p.default) in (bool, int, float):
            t = type(p.default)
        if t is not None:
            out[name] = t
    return out


def _typed_env_args(env_id: str, args: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """Each ``--env-arg`` value through the parser of the type its keyword declares: a boolean keyword takes
    ``true`` / ``false`` only (``no``, ``off``, ``2`` are errors, not a truthy string), a number keyword a
    finite number."""
    if not args:
        return args
    declared = _declared_types(env_id)
    out = []
    for key, value in args:
        t, name = declared.get(key), f"env-arg {key}"
        if t is bool:
            value = inputs.boolean(name, value)
        elif t is float:
            value = inputs.number(name, value, text=True)
        elif t is int:
            value = inputs.integer(name, value, text=True)
        out.append((key, value))
    return tuple(out)


def _show_args(args: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(f"{k}={v}" for k, v in args)


# ------------------------------------------------------------------ making
def _gymnasium() -> Any:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import gymnasium
    except ImportError:
        raise FdivError(_GYM_MISSING) from None
    return gymnasium


def _reason(e: BaseException) -> str:
    msg = str(e).strip().splitlines()[0] if str(e).strip() else ""
    msg = msg.split(" was raised from the environment creator")[0]
    if len(msg) > 200:
        msg = msg[:197] + "..."
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


def _check_registered(env_id: str) -> None:
    """Refuse an id gymnasium's registry does not know (before any other setting is checked)."""
    gym = _gymnasium()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if any(k.startswith(env_id + "-v") for k in gym.registry):  # unversioned: make takes the newest
            return
        try:
            gym.spec(env_id)
        except (gym.error.UnregisteredEnv, gym.error.DeprecatedEnv) as e:
            why = f": {_reason(e).split(': ', 1)[1]}" if isinstance(e, gym.error.DeprecatedEnv) else ""
            raise FdivError(_UNKNOWN.format(id=env_id, why=why)) from None
        except gym.error.Error:
            raise FdivError(_UNKNOWN.format(id=env_id, why="")) from None


def _make(env_id: str, env_args: tuple[tuple[str, Any], ...]) -> Any:
    """``gymnasium.make(env_id, **env_args)`` with every failure as one FdivError."""
    gym = _gymnasium()
    error = gym.error
    kwargs = dict(env_args)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return gym.make(env_id, **kwargs)
        except (error.UnregisteredEnv, error.DeprecatedEnv) as e:
            why = f": {_reason(e).split(': ', 1)[1]}" if isinstance(e, error.DeprecatedEnv) else ""
            raise FdivError(_UNKNOWN.format(id=env_id, why=why)) from None
        except error.DependencyNotInstalled as e:
            raise FdivError(f"env: {env_id} needs a dependency that is not installed: {_reason(e)}") from None
        except Exception as e:  # env constructors raise anything for bad keywords
            if type(e) is error.Error and "malformed environment id" in str(e).lower():
                raise FdivError(_UNKNOWN.format(id=env_id, why="")) from None
            if not kwargs:
                raise FdivError(f"env: {env_id} could not be made: {_reason(e)}") from None
            text = str(e)
            named = [(k, v) for k, v in env_args if repr(k) in text or f" {k}" in text or
                     (isinstance(v, str) and v and repr(v) in text)]
            raise FdivError(f"env-arg: {_show_args(named or env_args)} not accepted by {env_id}: "
                            f"{_reason(e)}") from None


def _close(env: Any) -> None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env.close()
    except Exception:  # pragma: no cover - closing a toy-text env does not fail
        pass


# ------------------------------------------------------------------ the expert
def optimal_q(P: np.ndarray, R: np.ndarray, gamma: float) -> np.ndarray:
    """The discounted optimal action values ``Q*(s, a) = R(s, a) + gamma sum_s' P(s'|s,a) V*(s')``.

    Value iteration from ``V = 0`` on the sparse transition matrix, until the
    sup-norm change of ``V`` is below ``VI_TOL * max(1, max |V|)``; the
    returned ``Q`` is ``R + gamma P V`` of the last iterate, so its Bellman
    optimality residual is at most ``gamma`` times that change and its
    distance from ``Q*`` at most ``gamma / (1 - gamma)`` times it.

    Args:
        P: transitions ``P[s, a, s']``, shape (S, A, S), or sparse ``P[(s, a), s']``, shape (S·A, S).
        R: expected rewards ``R[s, a]``, shape (S, A), finite.
        gamma: the discount, in (0, 1).

    Raises:
        FdivError: shapes that do not match, non-finite rewards, a gamma
            outside (0, 1), or no convergence within ``VI_MAX_ITER`` sweeps.
    """
    import numpy as np
    from scipy import sparse


    gamma = _check_gamma(gamma)
    R = np.asarray(R, dtype=float)
    if sparse.issparse(P):  # P[(s, a), s'], shape (S*A, S)
        S = P.shape[1]
        A = P.shape[0] // max(S, 1)
        if S == 0 or P.shape[0] != S * A:
            raise FdivError(f"transitions: expected a sparse (S*A, S) matrix (got {P.shape})")
        M = sparse.csr_matrix(P)
    else:
        P = np.asarray(P, dtype=float)
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise FdivError(f"transitions: expected shape (S, A, S) (got {P.shape})")
        S, A, _ = P.shape
        M = sparse.csr_matrix(P.reshape(S * A, S))
    if R.shape != (S, A):
        raise FdivError(f"reward: expected shape {(S, A)} (got {R.shape})")
    if not np.all(np.isfinite(R)):
        raise FdivError("reward: must be finite")
    r = R.reshape(S * A)
    V = np.zeros(S)
    change = math.inf
    for _ in range(VI_MAX_ITER):
        Q = r + gamma * (M @ V)
        V_new = Q.reshape(S, A).max(axis=1)
        change = float(np.max(np.abs(V_new - V)))
        V = V_new
        if change < VI_TOL * max(1.0, float(np.max(np.abs(V)))):
            return (r + gamma * (M @ V)).reshape(S, A)
    raise FdivError(f"gamma: value iteration did not converge within {VI_MAX_ITER} sweeps at gamma={gamma} "
                    f"(last change {change:.3g}); use a smaller gamma")
