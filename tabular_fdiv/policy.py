"""Tabular policies ``pi[s, a]``, batches ``pi[n, s, a]``, control noise and policy classes."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .errors import FdivError
from .mdp import check_distribution

__all__ = [
    "NoiseModel",
    "NOISE_MODELS",
    "get_noise",
    "as_policy_batch",
    "PolicySet",
    "deterministic_class",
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
                        f"(n, {n_states}, {n_actions}), got {np.shape(pi)}")
    return check_distribution(arr, field_name, axis=-1)


@dataclass(frozen=True)
class NoiseModel:
    """Control noise: the distribution of the *executed* action given the chosen one.

    Attributes:
        name: registry name.
        description: one line for the docs.
        apply: ``apply(pi[..., a], eps) -> pi_executed[..., a]``; linear in ``pi``.
    """

    name: str
    description: str
    apply: Callable[[np.ndarray, float], np.ndarray]

    def __call__(self, pi: np.ndarray, eps: float) -> np.ndarray:
        """The executed-action policy, same shape as ``pi`` (last axis: actions)."""
        if not 0.0 <= float(eps) <= 1.0:
            raise FdivError(f"eps: control noise must lie in [0, 1], got {eps!r}")
        return self.apply(np.asarray(pi, dtype=float), float(eps))


def _uniform(pi: np.ndarray, eps: float) -> np.ndarray:
    return (1.0 - eps) * pi + eps / pi.shape[-1]


def _uniform_other(pi: np.ndarray, eps: float) -> np.ndarray:
    A = pi.shape[-1]
    if A == 1:
        return pi.copy()
    return (1.0 - eps) * pi + eps * (1.0 - pi) / (A - 1)


def _none(pi: np.ndarray, eps: float) -> np.ndarray:
    return pi.copy()


NOISE_MODELS: dict[str, NoiseModel] = {
    m.name: m
    for m in (
        NoiseModel("uniform", "with probability eps the executed action is drawn uniformly "
                   "from all actions (the chosen one included)", _uniform),
        NoiseModel("uniform_other", "with probability eps the executed action is drawn "
                   "uniformly from the other actions", _uniform_other),
        NoiseModel("none", "the chosen action is executed (eps ignored)", _none),
    )
}


def get_noise(name: str | NoiseModel) -> NoiseModel:
    """Look up a control-noise model by name."""
    if isinstance(name, NoiseModel):
        return name
    key = str(name).strip().lower()
    if key not in NOISE_MODELS:
        raise FdivError(f"noise: unknown model {name!r} (known: {', '.join(NOISE_MODELS)})")
    return NOISE_MODELS[key]


@dataclass(frozen=True)
class PolicySet:
    """A named batch of policies.

    Attributes:
        pi: the policies ``pi[n, s, a]``, shape (n, S, A), rows summing to one.
        names: one name per policy, length n.
        choices: for deterministic classes the chosen action index per state,
            ``choices[n, s]`` (-1 where the state is not free), else ``None``.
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

    def index(self, name: str) -> int:
        """Position of a policy by name."""
        try:
            return self.names.index(name)
        except ValueError:
            raise FdivError(f"policy: unknown name {name!r} (known: {', '.join(self.names[:20])}"
                            f"{', ...' if len(self.names) > 20 else ''})") from None


def deterministic_class(n_states: int, n_actions: int, free_states: Sequence[int],
                        fixed: np.ndarray, *, noise: NoiseModel | str = "none", eps: float = 0.0,
                        namer: Callable[[np.ndarray], str] | None = None) -> PolicySet:
    """Every deterministic choice of action on ``free_states``, with control noise.

    Args:
        n_states: S.
        n_actions: A.
        free_states: the K states where the policy picks one action.
        fixed: ``fixed[s, a]``, shape (S, A): the (already executed) action
            distribution on the states that are not free; ignored on free states.
        noise: control-noise model applied to the chosen actions.
        eps: control-noise level.
        namer: maps ``choices[s]`` (-1 on fixed states) to a policy name;
            default: the action indices joined, e.g. ``"0.3.1"``.

    Returns:
        A :class:`PolicySet` of ``A**K`` policies, in lexicographic order of the
        choices (the first free state varies slowest).
    """
    free = np.asarray(free_states, dtype=int)
    K = free.size
    total = n_actions ** K
    codes = np.stack(np.unravel_index(np.arange(total), (n_actions,) * K), axis=-1) if K else np.zeros((1, 0), int)
    pi = np.broadcast_to(np.asarray(fixed, dtype=float), (codes.shape[0], n_states, n_actions)).copy()
    onehot = np.eye(n_actions)[codes]  # (n, K, A)
    pi[:, free, :] = get_noise(noise)(onehot, eps)
    choices = np.full((codes.shape[0], n_states), -1, dtype=int)
    choices[:, free] = codes
    namer = namer or (lambda c: ".".join(str(int(a)) for a in c[free]))
    names = tuple(namer(c) for c in choices)
    return PolicySet(pi, names, choices)
