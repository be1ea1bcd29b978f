"""Tabular policies ``pi[s, a]``, batches ``pi[n, s, a]``, control noise and policy classes."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import FdivError
from .mdp import check_distribution
from .noise import NOISE_MODELS, NoiseModel, get_noise  # re-exported: the registry lives there

__all__ = [
    "ProductClass",
    "MAX_MATERIALISE",
    "noisy_choices",
    "NoiseModel",
    "NOISE_MODELS",
    "get_noise",
    "as_policy_batch",
    "PolicySet",
]


def as_policy_batch(pi: object, n_states: int, n_actions: int, field_name: str = "policy") -> np.ndarray:
    """Validate a policy ``pi[s, a]`` or batch ``pi[n, s, a]``; return shape (n, S, A).

    Raises:
        FdivError: wrong shape, NaN, negative entries or rows off one.
    """
    try:
        arr = np.asarray(pi, dtype=float)
    except (TypeError, ValueError):
        raise FdivError(f"{field_name}: must be a (non-ragged) array of numbers") from None
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (n_states, n_actions):
        raise FdivError(f"{field_name}: expected shape ({n_states}, {n_actions}) or "
                        f"(n, {n_states}, {n_actions}), got {np.shape(arr)}")
    return check_distribution(arr, field_name, axis=-1)


@dataclass(frozen=True)
class PolicySet:
    """A named batch of policies.

    Attributes:
        pi: the policies ``pi[n, s, a]``, shape (n, S, A), rows summing to one.
        names: one name per policy, length n.
        choices: for product classes the option chosen at each state,
            ``choices[n, s]``, else ``None``.
    """

    pi: np.ndarray
    names: tuple[str, ...]
    choices: np.ndarray | None = None

    def __post_init__(self) -> None:
        pi = np.asarray(self.pi, dtype=float)
        if pi.ndim != 3:
            raise FdivError(f"policies: expected shape (n, S, A), got {pi.shape}")
        if len(self.names) != pi.shape[0]:
            raise FdivError(f"policies: {pi.shape[0]} policies but {len(self.names)} names")
        object.__setattr__(self, "pi", pi)
        object.__setattr__(self, "names", tuple(self.names))

    def __len__(self) -> int:
        return self.pi.shape[0]

    @property
    def size(self) -> int:
        """Number of policies."""
        return self.pi.shape[0]

    def chunk(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray | None]:
        """Policies ``lo .. hi - 1``: ``(pi[n, s, a], choices[n, s] or None)``."""
        return self.pi[lo:hi], None if self.choices is None else self.choices[lo:hi]

    def name_of(self, i: int) -> str:
        """The name of policy ``i``."""
        return self.names[int(i)]

    def index(self, name: str) -> int:
        """Position of a policy by name."""
        try:
            return self.names.index(name)
        except ValueError:
            raise FdivError(f"policy: unknown name {name!r} (known: {', '.join(self.names[:20])}"
                            f"{', ...' if len(self.names) > 20 else ''})") from None


#: Largest class :meth:`ProductClass.materialise` builds as one array.
MAX_MATERIALISE = 1 << 20


@dataclass(frozen=True)
class ProductClass:
    """Policies that pick one of a few action distributions at every state, independently.

    ``pi(. | s) = options[s][k_s]`` for a choice vector ``k``; policies are
    numbered in lexicographic order of ``k`` (state 0 varies slowest).  The
    paper's classes are of this kind: the bandit's {A, B, M} (one state, three
    options) and the gridworld's one-move-per-state class under control noise.
    The class is never built whole unless asked (:meth:`materialise`).

    Attributes:
        options: per state, the executed action distributions ``options[s][k, a]``.
        labels: per state, a label for each option.
        namer: maps a choice vector ``k[s]`` to a policy name (default: labels joined by '.').
    """

    options: tuple[np.ndarray, ...]
    labels: tuple[tuple[str, ...], ...]
    namer: Callable[[np.ndarray], str] | None = None

    def __post_init__(self) -> None:
        opts = tuple(np.atleast_2d(np.asarray(o, dtype=float)) for o in self.options)
        if not opts:
            raise FdivError("policy class: needs at least one state")
        A = opts[0].shape[1]
        seen: set[int] = set()  # states usually share one options array: validate each array once
        for s, o in enumerate(opts):
            if o.ndim != 2 or o.shape[1] != A or o.shape[0] == 0:
                raise FdivError(f"policy class: options of state {s} must have shape (k, {A}), got {o.shape}")
            if id(o) not in seen:
                check_distribution(o, f"policy class options[{s}]", axis=-1)
                seen.add(id(o))
        if len(self.labels) != len(opts) or any(len(lb) != o.shape[0] for lb, o in zip(self.labels, opts)):
            raise FdivError("policy class: one label per option and state")
        object.__setattr__(self, "options", opts)
        object.__setattr__(self, "labels", tuple(tuple(str(x) for x in lb) for lb in self.labels))

    @cached_property
    def sizes(self) -> tuple[int, ...]:
        """Number of options per state (computed once: callers index it per state)."""
        return tuple(o.shape[0] for o in self.options)

    @property
    def size(self) -> int:
        """Number of policies (a Python int: may exceed any index type)."""
        return math.prod(self.sizes)

    def __len__(self) -> int:
        return self.size

    def choices(self, index: int | np.ndarray) -> np.ndarray:
        """Choice vectors ``k[n, s]`` of policies by their index in the class (``k[s]`` for one index)."""
        scalar = np.ndim(index) == 0
        idx = np.atleast_1d(np.asarray(index, dtype=np.int64 if self.size < 2**63 else object))
        out = np.empty((idx.size, len(self.sizes)), dtype=np.int64)
        for s in range(len(self.sizes) - 1, -1, -1):  # mixed radix, the last state fastest
            out[:, s] = (idx % self.sizes[s]).astype(np.int64)
            idx = idx // self.sizes[s]
        return out[0] if scalar else out

    def index(self, choices: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`choices`."""
        k = np.atleast_2d(np.asarray(choices, dtype=np.int64))
        idx = np.zeros(k.shape[0], dtype=np.int64 if self.size < 2**63 else object)
        for s, size in enumerate(self.sizes):
            idx = idx * size + k[:, s]
        return idx

    def policies(self, choices: np.ndarray) -> np.ndarray:
        """The executed policies ``pi[n, s, a]`` for choice vectors ``k[n, s]``."""
        k = np.atleast_2d(choices)
        return np.stack([self.options[s][k[:, s]] for s in range(k.shape[1])], axis=1)

    def chunk(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """Policies ``lo .. hi - 1``: ``(pi[n, s, a], choices[n, s])``."""
        k = self.choices(np.arange(lo, hi))
        return self.policies(k), k

    def name_of(self, i: int) -> str:
        """The name of policy ``i``."""
        return self.name(self.choices(int(i)))

    def name(self, choice: np.ndarray) -> str:
        """The name of the policy with choice vector ``choice[s]``."""
        if self.namer is not None:
            return self.namer(np.asarray(choice))
        return ".".join(self.labels[s][int(c)] for s, c in enumerate(choice))

    def materialise(self, limit: int = MAX_MATERIALISE) -> PolicySet:
        """The whole class as a :class:`PolicySet` (refused beyond ``limit`` policies)."""
        n = self.size
        if n > limit:
            raise FdivError(f"policy class: {n} policies exceed the limit {limit} for building the class "
                            "as one array; evaluate it in chunks instead")
        pi, k = self.chunk(0, n)
        return PolicySet(pi, tuple(self.name(c) for c in k), k)


def noisy_choices(n_actions: int, noise: NoiseModel | str, eps: float) -> np.ndarray:
    """The executed distributions of the ``A`` one-hot choices under control noise, shape (A, A)."""
    return get_noise(noise)(np.eye(n_actions), eps)
