"""Control-noise models: the distribution of the executed action given the chosen one (their registry).

Kept apart from :mod:`.policy` and free of numpy at import time: the command
line reads the models' names (``--noise`` choices) when it builds a command's
options, ``fdiv enumerate --help`` included, without loading the library's
arrays.  :mod:`.policy` re-exports every name here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import FdivError
from .registry import Registry

if TYPE_CHECKING:
    import numpy as np

__all__ = ["NoiseModel", "NOISE_MODELS", "get_noise"]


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
        import numpy as np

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


#: The control-noise models, by name (``NOISE_MODELS.register(NoiseModel(...))`` adds one).
NOISE_MODELS: Registry[NoiseModel] = Registry("noise", "model", (
    NoiseModel("uniform", "with probability eps the executed action is drawn uniformly "
               "from all actions (the chosen one included)", _uniform),
    NoiseModel("uniform_other", "with probability eps the executed action is drawn "
               "uniformly from the other actions", _uniform_other),
    NoiseModel("none", "the chosen action is executed (eps ignored)", _none),
))


def get_noise(name: str | NoiseModel) -> NoiseModel:
    """Look up a control-noise model by name."""
    if isinstance(name, NoiseModel):
        return name
    return NOISE_MODELS.lookup(name)
