"""The paper's bandit (section 5's three-armed bandit under control noise) as a problem factory."""


from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, ClassVar

from ..noise import NOISE_MODELS, get_noise
from .record import Settings, check_eps, option

if TYPE_CHECKING:  # numpy and the core load when a problem is built (fdiv --help reads the options only)
    from .record import Problem


@dataclass(frozen=True)
class BanditSettings(Settings):
    """The paper's bandit (section 6.1).

    Attributes:
        eps: the paper's eps0, in [0, 0.5] (so that M is a distribution).
        noise: control-noise model of the expert, A and B.
    """

    kind: ClassVar[str] = "bandit"
    eps: float = option(0.28, type=float, help="Control noise of the class (bandit: the paper's eps0, in [0, 0.5]; "
                                                "gridworld: eps1; gymnasium: of the class and the expert; files: "
                                                "overrides the file's).")
    noise: str = option("uniform", help="Control-noise model of the class and the expert.",
                        choices=lambda: tuple(NOISE_MODELS))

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
        import numpy as np

        from ..mdp import FiniteMDP
        from ..parametric import bandit_family
        from ..policy import ProductClass
        from .record import ClassSpec, Modes, Problem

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


