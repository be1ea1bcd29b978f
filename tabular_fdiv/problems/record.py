"""The typed problem: one record that every analysis takes.

A :class:`Problem` holds the MDP, the expert's executed policy, the policy
class, and the optional pieces some analyses need: a parametric family (for
landscapes and policy gradient), a mode classifier (for ``collapsed`` /
``mode``), a grid layout (for arrow displays) and the typed settings that
built it.  Every environment factory (:mod:`tabular_fdiv.problems`: the paper's
bandit and gridworld, JSON files, gymnasium toy-text) builds the whole record,
so no module outside the factories asks which environment it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, field, fields
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar

from .. import inputs
from ..errors import FdivError
from ..noise import get_noise

if TYPE_CHECKING:  # numpy and the core's arrays load when a problem is built, not when its options are read
    import numpy as np

    from ..mdp import FiniteMDP
    from ..policy import PolicySet, ProductClass

__all__ = [
    "Problem",
    "Settings",
    "CustomSettings",
    "ClassSpec",
    "CLASS_KINDS",
    "GridLayout",
    "Modes",
    "deterministic_class",
    "check_eps",
    "check_int",
    "check_json_int",
    "json_repr",
    "OptionSpec",
    "option",
    "MAX_HORIZON",
]

#: The kinds of policy class a problem declares.
CLASS_KINDS = ("deterministic", "listed")


def check_eps(name: str, eps: object, lo: float = 0.0, hi: float = 1.0) -> float:
    """A number in ``[lo, hi]`` (booleans and strings refused; integers of any size checked before conversion)."""
    return inputs.number(name, eps, lo=lo, hi=hi)


def check_int(name: str, value: object, lo: int, hi: int | None = None) -> int:
    """A Python or numpy integer (not a bool, not a float, not a string) in ``[lo, hi]``, as an int."""
    return inputs.integer(name, value, lo, hi)


@dataclass(frozen=True)
class OptionSpec:
    """A settings field offered as a command-line option (declared once, on the settings record).

    Attributes:
        name: the field (and keyword) name.
        flag: its spelling on the command line (``--eps``; ``--obstacle`` for a repeatable one).
        type: ``float``, ``int`` or ``str`` (what one value on the command line is).
        help: what it means for this factory.
        choices: the allowed values (a tuple, or a callable returning one, read from a registry), or ``None``.
        multiple: repeatable (the field takes a list).
    """

    name: str
    flag: str
    type: type
    help: str
    choices: Any = None
    multiple: bool = False

    def choice_names(self) -> tuple[str, ...] | None:
        """The allowed values, read now (``None``: any value of :attr:`type`)."""
        c = self.choices() if callable(self.choices) else self.choices
        return None if c is None else tuple(c)


def option(default: Any = MISSING, *, help: str, type: type = str, flag: str | None = None, choices: Any = None,
           multiple: bool = False) -> Any:
    """A settings field that is also a command-line option of every command that takes a problem.

    ``flag`` defaults to ``--name`` with dashes; ``choices`` (a tuple or a callable) become an Enum there.
    """
    spec = {"help": help, "type": type, "flag": flag, "choices": choices, "multiple": multiple}
    return field(default=default, metadata={"option": spec})


@dataclass(frozen=True)
class Settings:
    """Base of the typed settings records, one per environment kind.

    A record is validated on construction and rebuilds its problem with
    :meth:`build`; :func:`dataclasses.replace` on it and ``build()`` give the
    same problem under another reading (e.g. another ``eps``).
    """

    kind: ClassVar[str] = "settings"

    def build(self) -> "Problem":  # pragma: no cover - every kind overrides it
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data (for reports and JSON)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = [list(x) if isinstance(x, tuple) else x for x in v]
            elif isinstance(v, Mapping):
                v = dict(v)
            out[f.name] = v
        return out

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """The options this kind accepts (its field names)."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def cli_options(cls) -> tuple[OptionSpec, ...]:
        """The fields declared with :func:`option`: the command-line options of this kind, in field order."""
        out = []
        for f in fields(cls):
            meta = f.metadata.get("option")
            if meta is not None:
                flag = meta["flag"] or "--" + f.name.replace("_", "-")
                out.append(OptionSpec(f.name, flag, meta["type"], meta["help"], meta["choices"], meta["multiple"]))
        return tuple(out)


@dataclass(frozen=True)
class CustomSettings(Settings):
    """Settings of a problem built by hand (no factory)."""

    kind: ClassVar[str] = "custom"


@dataclass(frozen=True)
class ClassSpec:
    """How a policy class was built.

    Attributes:
        kind: ``deterministic`` (one action per state, executed under control
            noise ``noise`` at level ``eps``) or ``listed`` (an explicit list
            of executed policies).
        noise: the control-noise model of the class's own choices (and of the
            parametric family).
        eps: its level, in [0, 1].
    """

    kind: str = "deterministic"
    noise: str = "uniform"
    eps: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in CLASS_KINDS:
            raise FdivError(f"class.kind: unknown kind {self.kind!r} (known: {', '.join(CLASS_KINDS)})")
        object.__setattr__(self, "noise", get_noise(self.noise).name)
        object.__setattr__(self, "eps", check_eps("eps", self.eps))

    def to_dict(self) -> dict[str, Any]:
        """``{"kind", "noise", "eps"}`` (for a listed class: the noise of its parametric family)."""
        return {"kind": self.kind, "noise": self.noise, "eps": self.eps}


def deterministic_class(mdp: FiniteMDP, spec: ClassSpec, *, fixed: Mapping[int, tuple[np.ndarray, str]] | None = None,
                        layout: "GridLayout | None" = None) -> ProductClass:
    """One action per state, executed under the spec's control noise: ``A ** S`` policies.

    Args:
        mdp: the MDP (its action labels name the options).
        spec: the class spec (``kind`` must be ``deterministic``).
        fixed: states with a single option, ``{s: (distribution[A], label)}``
            (e.g. a terminal or an obstacle).
        layout: names policies as grid rows of letters (see :meth:`GridLayout.namer`);
            default: option labels joined by '.'.
    """
    import numpy as np

    from ..policy import ProductClass, noisy_choices

    moves = noisy_choices(mdp.n_actions, spec.noise, spec.eps)
    fixed = dict(fixed or {})
    options = tuple(np.asarray(fixed[s][0], dtype=float)[None] if s in fixed else moves for s in range(mdp.n_states))
    labels = tuple((fixed[s][1],) if s in fixed else mdp.actions for s in range(mdp.n_states))
    return ProductClass(options, labels, namer=None if layout is None else layout.namer(labels))


@dataclass(frozen=True)
class GridLayout:
    """Where the states of a grid problem lie, for grid displays and figures.

    Attributes:
        rows, cols: the grid; cell (r, c) is state ``r * cols + c`` (states
            beyond ``rows * cols``, such as absorbing copies, are not drawn).
        start: the start state (drawn bold), or ``None``.
        marks: ``{state: letter}`` for cells drawn as a letter instead of an
            action (terminal ``T``, obstacle ``#``, hole ``H``, goal ``G``).
        centre: the cell the paper's expert avoids (gridworld), or ``None``.
    """

    rows: int
    cols: int
    start: int | None = None
    marks: Mapping[int, str] = field(default_factory=dict)
    centre: int | None = None

    def cell(self, s: int) -> tuple[int, int]:
        """``(row, col)`` of state ``s``."""
        return divmod(int(s), self.cols)

    def namer(self, labels: tuple[tuple[str, ...], ...]) -> Callable[[np.ndarray], str]:
        """Policy names as grid rows: the first letter of each chosen option's label (upper case),
        single-option states by their label, rows joined by '/' (states beyond the grid after '|')."""
        letters = [tuple(str(x)[:1].upper() for x in lb) for lb in labels]
        if any(len(set(lt)) != len(lt) for lt in letters):  # ambiguous first letters: option numbers
            letters = [tuple(str(i) for i in range(len(lb))) if len(lb) > 1 else (lb[0],) for lb in labels]
        rows, cols, n_grid = self.rows, self.cols, self.rows * self.cols

        def name(choice: np.ndarray) -> str:
            cells = [letters[s][int(k)] for s, k in enumerate(choice)]
            grid = "/".join("".join(cells[r * cols:(r + 1) * cols]) for r in range(rows))
            return grid if len(cells) == n_grid else grid + "|" + "".join(cells[n_grid:])
        return name

    def to_dict(self) -> dict[str, Any]:
        """Plain data: rows, cols, start, marks (as ``[[state, letter], ...]``), centre."""
        return {"rows": self.rows, "cols": self.cols, "start": self.start,
                "marks": [[int(s), m] for s, m in sorted(self.marks.items())], "centre": self.centre}


@dataclass(frozen=True)
class Modes:
    """A mode classifier over average state-action mass.

    A policy's ``share`` is the average state-action mass on its busiest mode
    divided by the mass inside ``scope``; the policy *collapses* onto that mode
    when the share exceeds 1/2 (one mode outweighs the other modes and the
    interpolation together).  On the bandit the modes are actions a and b and
    the scope is the whole state, so ``share = max(a, b) / (a + b + c)``; on the
    gridworld the modes are the side columns and the scope every state but the
    start and the terminal.

    Attributes:
        names: mode names, length m.
        masks: ``masks[m, s, a]``: the state-action pairs of each mode.
        scope: ``scope[s, a]``: the pairs the share is taken over (default:
            every action at the states the modes mention).
    """

    names: tuple[str, ...]
    masks: np.ndarray
    scope: np.ndarray | None = None

    def __post_init__(self) -> None:
        import numpy as np

        masks = np.asarray(self.masks, dtype=bool)
        if masks.ndim != 3 or masks.shape[0] != len(self.names) or masks.shape[0] < 1:
            raise FdivError(f"modes: expected one [S][A] mask per mode name, got shape {masks.shape}")
        if len(set(self.names)) != len(self.names):
            raise FdivError(f"modes: names must be distinct (got {list(self.names)})")
        used = np.asarray(masks.any(axis=(0, 2)))  # the states the modes mention
        scope = used[:, None].repeat(masks.shape[2], axis=1) if self.scope is None \
            else np.asarray(self.scope, dtype=bool)
        if scope.shape != masks.shape[1:]:
            raise FdivError(f"modes.scope: expected shape {masks.shape[1:]} (got {scope.shape})")
        masks.setflags(write=False)
        scope.setflags(write=False)
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "masks", masks)
        object.__setattr__(self, "scope", scope)

    def classify(self, sa: np.ndarray) -> tuple[bool, str, float]:
        """``(collapsed, busiest mode, share)`` of an average state-action distribution ``sa[s, a]``."""
        import numpy as np

        mass = np.einsum("msa,sa->m", self.masks, sa)
        total = float(np.sum(sa, where=np.asarray(self.scope)))
        k = int(np.argmax(mass))  # ties: the first mode
        share = float(mass[k]) / total if total > 0 else 0.0
        return bool(share > 0.5), self.names[k], share

    def to_dict(self) -> dict[str, Any]:
        """``{"modes": {name: [[s, a], ...]}, "mode_scope": [[s, a], ...]}`` (the JSON format)."""
        import numpy as np

        return {"modes": {n: np.argwhere(m).tolist() for n, m in zip(self.names, self.masks)},
                "mode_scope": np.argwhere(np.asarray(self.scope)).tolist()}


@dataclass(frozen=True)
class Problem:
    """An imitation problem: MDP, expert, policy class, and what some analyses need.

    Attributes:
        mdp: the MDP (its labels name states and actions).
        expert: the expert's executed policy ``pi*[s, a]``, shape (S, A).
        policy_class: a :class:`ProductClass` (one option per state, never
            built whole unless asked) or an explicit :class:`PolicySet`;
            executed policies, control noise included.
        settings: the typed settings record that built it.
        class_spec: how the class was built (``None``: by hand).
        family_factory: ``family_factory(**options)`` builds the parametric
            family (:mod:`tabular_fdiv.parametric`); ``None``: the per-state
            softmax family under the class's noise.
        family_options: the option names ``family_factory`` accepts.
        modes: the mode classifier, or ``None`` (no ``collapsed`` / ``mode``).
        layout: the grid layout, or ``None``.
        named_policies: policies by name (a file's; always ``expert`` and
            ``uniform``), for ``fdiv occupancy`` and ``fdiv divergence``.
    """

    mdp: FiniteMDP
    expert: np.ndarray
    policy_class: ProductClass | PolicySet
    settings: Settings = field(default_factory=CustomSettings)
    class_spec: ClassSpec | None = None
    family_factory: Callable[..., Any] | None = None
    family_options: tuple[str, ...] = ()
    modes: Modes | None = None
    layout: GridLayout | None = None
    named_policies: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        import numpy as np

        from ..policy import ProductClass, as_policy_batch

        S, A = self.mdp.n_states, self.mdp.n_actions
        expert = as_policy_batch(self.expert, S, A, "expert")[0]
        expert.setflags(write=False)
        object.__setattr__(self, "expert", expert)
        named = {k: as_policy_batch(v, S, A, f"policies.{k}")[0] for k, v in self.named_policies.items()}
        named.setdefault("expert", expert)
        named.setdefault("uniform", np.full((S, A), 1.0 / A))
        object.__setattr__(self, "named_policies", named)
        pc = self.policy_class
        shape = (len(pc.options), pc.options[0].shape[1]) if isinstance(pc, ProductClass) else pc.pi.shape[1:]
        if tuple(shape) != (S, A):
            raise FdivError(f"policy class: expected policies over {S} states and {A} actions (got {tuple(shape)})")
        if self.modes is not None and self.modes.masks.shape[1:] != (S, A):
            raise FdivError(f"modes: expected [S][A] masks of shape {(S, A)} (got {self.modes.masks.shape[1:]})")

    @property
    def kind(self) -> str:
        """The environment kind (``bandit``, ``gridworld``, ``file``, ``gym``, ``custom``)."""
        return self.settings.kind

    @cached_property
    def policies(self) -> PolicySet:
        """The whole class as one array ``pi[n, s, a]`` (product classes up to 2**20 policies)."""
        from ..policy import ProductClass

        pc = self.policy_class
        return pc.materialise() if isinstance(pc, ProductClass) else pc

    def family(self, **options: Any) -> Any:
        """The parametric family; options (e.g. the bandit's ``mapping``) that do not apply are refused."""
        given = {k: v for k, v in options.items() if v is not None}
        for k in given:
            if k not in self.family_options:
                known = "options: " + ", ".join(self.family_options) if self.family_options else "no family options"
                raise FdivError(f"{k}: does not apply to {self.kind} problems ({known})")
        if self.family_factory is not None:
            return self.family_factory(**given)
        from ..parametric import softmax_family

        return softmax_family(self)

    def classify(self, pi: np.ndarray) -> tuple[bool | None, str | None, float | None]:
        """``(collapsed, mode, share)`` of an executed policy ``pi[s, a]``; ``(None, None, None)`` without modes."""
        if self.modes is None:
            return None, None, None
        from ..occupancy import state_action_distribution

        return self.modes.classify(state_action_distribution(self.mdp, pi))

    def describe(self) -> dict[str, Any]:
        """What the problem is, for reports: kind, name, sizes, settings, class."""
        return {"kind": self.kind, "name": self.mdp.name, "states": self.mdp.n_states,
                "actions": self.mdp.n_actions, "horizon": self.mdp.horizon,
                "class": None if self.class_spec is None else self.class_spec.to_dict(),
                "class_size": json_count(self.policy_class.size), "settings": self.settings.to_dict()}


def json_count(n: int) -> int | str:
    """A count for JSON: the integer up to 10^18, beyond it its decimal exponent form ``"1.23e+54185"``.

    (Class sizes such as ``4^90000`` have tens of thousands of digits, more than
    Python prints as one integer.)
    """
    n = int(n)
    if n < 10**18:
        return n
    digits = len(str(n)) if n.bit_length() < 10_000 else None
    if digits is None:  # log10 from the bit length: exact enough for the exponent and 3 digits of mantissa
        log = math.log10(n >> (n.bit_length() - 64)) + (n.bit_length() - 64) * math.log10(2)
    else:
        log = math.log10(int(str(n)[:17])) + digits - 17
    exp = math.floor(log)
    return f"{10 ** (log - exp):.2f}e+{exp}"


#: Largest horizon a factory or a file accepts.
MAX_HORIZON = 1_000_000


def check_json_int(name: str, value: object, lo: int, hi: int | None = None) -> int:
    """:func:`check_int`, showing a bad value as the JSON file spells it."""
    return inputs.integer(name, value, lo, hi)


def json_repr(x: object, width: int = 80) -> str:
    """A value as the JSON file spells it (``null``, ``true``, ``"3"``), shortened; Python's repr where JSON has
    none."""
    return inputs.shown(x, width)
