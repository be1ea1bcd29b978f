"""H3 (section 6.1): the policy-gradient landscapes, exactly (basins of attraction) and over seeds.

* :func:`exact_basins`: on a one-dimensional landscape (the bandit's angle, or the gridworld's
  one-dimensional *slice*: the start state's angle with every other angle at the family's reference),
  every local minimum and maximum of the exact objective ``J(theta) = D_f(expert, pi_theta)`` and the
  basin of attraction of each minimum under the exact gradient flow ``dtheta/dt = -J'(theta)``.  On a
  circle the flow of a smooth ``J`` carries every angle to the minimum between the two maxima around
  it, so a basin is the arc between two neighbouring maxima and its share of the initial angles is
  the arc's length over ``2 pi``.  The critical points are the sign changes of the exact derivative
  (:func:`~tabular_fdiv.parametric.gradient`) on a grid, refined by Brent's method
  (``scipy.optimize.brentq``, ``xtol`` 1e-13), so the shares are exact up to that tolerance.  (A
  critical point where ``J'`` touches zero without changing sign would be missed; the tests compare
  with the flow integrated from a fine grid of initial angles.)
* :func:`outcome`: each minimum's policy as one of :data:`OUTCOMES` (rule: :data:`OUTCOME_RULE`).
* :func:`h3_basin_study`: the basin shares of the three outcomes per divergence under every reading
  of :data:`H3_READINGS`, and the verdicts of the :data:`H3_CLAIMS` computed from them
  (:func:`~tabular_fdiv.paper.readings.verdict`).
* :func:`h3_experiment`: many seeds (random initial angles) per algorithm, exact or sampled updates;
  the share that collapse with its Wilson 95% interval (:func:`wilson_interval`), the three outcomes,
  and the graded statistic (the mean share on the busier mode) next to the binary one.

Learner-noise readings (:data:`LEARNERS`, :func:`with_learner`): the appendix says "the probability
of executing the discrete actions a, b, c is softmax[A(V + 1)]" (``softmax``: the softmax is the
executed distribution), while the toolkit's families execute the softmax under the environment's
control noise, like the expert and the H1 classes (``noisy``, the family default).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import itertools
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ..divergences import Divergence, get_divergence
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..errors import FdivError
from ..analysis.learning import CURVE, Progress, f_vim_exact_batch, get_algorithm, train
from ..occupancy import state_action_distribution
from ..parametric import divergence_values, gradient, objective
from ..problems.record import Problem
from ..margins import Margin, all_of, compare, greater, less
from ..resources import FLOAT, require
from .readings import Outcome, grid, reading_label, verdict

__all__ = ["h3_experiment", "wilson_interval", "LEARNERS", "with_learner", "OUTCOMES", "OUTCOME_RULE",
           "COLLAPSE_SHARE", "COLLAPSE_RATIO", "outcome", "Minimum", "Basins", "exact_basins", "landscape_slice",
           "BORDERLINE", "H3_READINGS", "H3_CLAIMS", "H3Claim", "h3_basin_study", "basins_markdown", "SLICE_LABEL",
           "SHARE", "LOCAL_MARGINS", "local_minima_outcomes", "h3_both_outcomes"]

#: The learner-noise readings: ``noisy`` (the softmax chosen, executed under the problem's control
#: noise: the toolkit's family default) and ``softmax`` (the softmax executed as it is: the appendix).
LEARNERS = ("noisy", "softmax")

#: The three outcomes of a policy, in the order the tables and figures use.
OUTCOMES = ("collapsed", "interpolating", "balanced")

#: The busier mode's share above which a policy collapses (the problem's own classifier's 1/2).
COLLAPSE_SHARE = 0.5

#: The busier mode must hold at least this many times the quieter mode's share to collapse (a margin:
#: a policy 0.54 / 0.38 on the two modes has share above 1/2 but plays both).
COLLAPSE_RATIO = 2.0

#: How :func:`outcome` names a policy.
OUTCOME_RULE = ("shares over the problem's mode scope (bandit: all of a, b, c; gridworld: every state but "
                "the start and the terminal), busier mode m1, quieter mode m2, interpolation x (the scope "
                "outside every mode: the bandit's c, the gridworld's centre column): collapsed if m1 > 1/2 "
                "(it outweighs the other mode and the interpolation together: Problem.classify's rule) and "
                "m1 >= 2 m2 (one mode, not both); otherwise interpolating if x >= m2, balanced if m2 > x "
                "(the two modes carry more than the interpolation)")

#: How the gridworld's one-dimensional landscape is cut from its one-angle-per-state family.
SLICE_LABEL = ("one-dimensional slice: the start state's angle, every other state's angle at the family's "
               "reference (pointing at the expert's most likely action)")

#: Two minima whose values differ by less than this (absolute, plus as much relative) are both global;
#: two shares that differ by less than this are tied.
TIE = 1e-9

#: A minimum whose :func:`outcome` margin is below this is *borderline* (the tables mark its cells).
BORDERLINE = 0.01

#: The margin of basin shares and minimum values in every H3 rule: exact up to Brent's tolerance on the
#: critical angles (1e-13), so relative 1e-9 with an absolute floor of 1e-9.
SHARE = Margin(rel=TIE, abs=TIE, why="exact basin shares: relative and absolute 1e-9")

#: The local-minimum claim's margin readings: the exact one (the default) and a substantive one, a share of
#: 0.01 of the initial angles, below which "more susceptible" is read as a tie.
LOCAL_MARGINS = {"exact": SHARE, "0.01": Margin(rel=0.0, abs=0.01, why="a share of 0.01 of the initial angles")}


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval for ``k`` successes in ``n`` trials (default: 95%, ``z = Phi^-1(0.975)``).

    ``(c - h, c + h)`` with ``c = (k + z^2 / 2) / (n + z^2)`` and
    ``h = z / (n + z^2) sqrt(k (n - k) / n + z^2 / 4)``; ``(0, 1)`` for ``n = 0``.
    """
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise FdivError(f"wilson: need 0 <= k <= n, got k = {k}, n = {n}")
    if n == 0:
        return 0.0, 1.0
    z2 = z * z
    c = (k + z2 / 2) / (n + z2)
    h = z / (n + z2) * math.sqrt(k * (n - k) / n + z2 / 4)
    return max(0.0, c - h), min(1.0, c + h)


def with_learner(problem: Problem, learner: str = "noisy") -> Problem:
    """The problem under a learner-noise reading (:data:`LEARNERS`).

    ``noisy`` returns the problem as it is (its family executes the softmax under the problem's
    control noise); ``softmax`` returns a copy whose family executes the softmax as it is (noise
    ``none``): every other piece (MDP, expert, class, modes, family options such as ``mapping``) is
    the problem's.
    """
    if learner not in LEARNERS:
        raise FdivError(f"learner: unknown reading {learner!r} (known: {', '.join(LEARNERS)})")
    if learner == "noisy":
        return problem
    base = problem.family

    def factory(**options: Any) -> Any:
        return replace(base(**options), noise="none", eps=0.0)

    return replace(problem, family_factory=factory)


# ------------------------------------------------------------------ outcomes
def outcome(problem: Problem, pi: np.ndarray, *, threshold: float = COLLAPSE_SHARE,
            ratio: float = COLLAPSE_RATIO, tol: Margin | None = None) -> dict[str, Any]:
    """One executed policy ``pi[s, a]`` as collapsed, interpolating or balanced (:data:`OUTCOME_RULE`).

    Every comparison of the rule (``m1 > threshold``, ``m1 >= ratio m2``, ``x >= m2``) goes through
    :func:`tabular_fdiv.margins.compare` under ``tol`` (default :data:`SHARE`, the shares are exact): a
    difference within it is a tie and decides nothing, so the policy's outcome is then any of ``tied``.

    Returns:
        ``{"outcome", "tied", "mode" (the busier mode), "share" (its share, as Problem.classify),
        "masses": {mode: share}, "interpolation": share outside every mode, "margin"}``; ``outcome`` is the
        rule read without margins (what the tables show); ``tied`` is ``()`` when every comparison is decided
        beyond ``tol``, else the outcomes the ties leave open (in :data:`OUTCOMES` order; ``outcome`` among
        them); ``margin`` is how far the outcome is from flipping, in share: collapsed
        ``min(m1 - threshold, m1 - ratio m2)``; otherwise ``min(max(threshold - m1, ratio m2 - m1), |x - m2|)``.

    Raises:
        FdivError: the problem has no mode classifier.
    """
    modes = problem.modes
    if modes is None:
        raise FdivError("outcome: the problem has no modes (collapsed / interpolating / balanced need them)")
    tol = SHARE if tol is None else tol
    sa = state_action_distribution(problem.mdp, np.asarray(pi, dtype=float))
    assert modes.scope is not None  # Modes.__post_init__ fills in the default scope
    total = float(np.sum(sa, where=modes.scope))
    frac = np.einsum("msa,sa->m", modes.masks, sa) / total if total > 0 else np.zeros(len(modes.names))
    k = int(np.argmax(frac))
    share = float(frac[k])
    second = float(np.max(np.delete(frac, k))) if frac.size > 1 else 0.0
    x = max(0.0, 1.0 - float(frac.sum()))
    above = compare(share, threshold, tol).order
    one_mode = compare(share, ratio * second, tol).order
    spread = compare(x, second, tol).order
    # The label read without margins (the tables' shares add up by it); the verdicts read ``tied``.
    if share > threshold and share >= ratio * second:
        name, margin = "collapsed", min(share - threshold, share - ratio * second)
    else:
        name = "interpolating" if x >= second else "balanced"
        margin = min(max(threshold - share, ratio * second - share), abs(x - second))
    collapsed = all_of([None if above == "tie" else above == "greater",
                        None if one_mode == "tie" else one_mode == "greater"])
    others = {"greater": ("interpolating",), "less": ("balanced",), "tie": ("interpolating", "balanced")}[spread]
    open_ = {True: ("collapsed",), False: others, None: ("collapsed", *others)}[collapsed]
    tied = tuple(o for o in OUTCOMES if o in open_) if len(open_) > 1 else ()
    return {"outcome": name, "tied": tied, "mode": modes.names[k], "share": share,
            "masses": {n: float(f) for n, f in zip(modes.names, frac)}, "interpolation": x, "margin": float(margin)}


# ------------------------------------------------------------------ basins
def landscape_slice(problem: Problem,
                    family: Any) -> tuple[Callable[[float | np.ndarray], np.ndarray], int, str | None]:
    """``(lift, k, label)``: angles ``x[K]`` to parameters ``theta[K, dim]``, the moving coordinate, the label.

    One-parameter families: the angle itself (``label`` ``None``).  Larger families: the slice of
    :func:`~tabular_fdiv.analysis.learning.landscape` (:data:`SLICE_LABEL`): the free state with the most
    initial mass moves, every other state at the family's reference.
    """
    if family.dim == 1:
        return (lambda x: np.asarray(x, dtype=float).reshape(-1, 1)), 0, None
    ref = family.reference(problem.expert)
    k0 = int(np.argmax(problem.mdp.rho0[family.free]))
    return (lambda x: family.slice(np.asarray(x, dtype=float).reshape(-1), ref, k0)), k0, SLICE_LABEL


@dataclass(frozen=True)
class Minimum:
    """One local minimum of a one-dimensional landscape and its basin of attraction.

    Attributes:
        theta: the minimum's angle, in [-pi, pi).
        lo, hi: the maxima that bound its basin: the basin is the arc from ``lo`` counter-clockwise to
            ``hi`` (``lo == hi`` when it is the only minimum).
        share: the basin's share of the circle of initial angles.
        value: the objective at the minimum.
        is_global: whether its value ties the least one (within :data:`TIE`).
        outcome, mode, mode_share, interpolation, margin: :func:`outcome` of its policy.
        tied: the outcomes its policy ties between under :data:`SHARE` (``()``: decided), :func:`outcome`.
    """

    theta: float
    lo: float
    hi: float
    share: float
    value: float
    is_global: bool
    outcome: str
    mode: str
    mode_share: float
    interpolation: float
    margin: float
    tied: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class Basins:
    """The exact basins of attraction of one divergence's gradient flow on a one-dimensional landscape.

    Attributes:
        divergence: the registry key.
        minima: the local minima, by angle.
        maxima: the local maxima (the basins' boundaries), by angle.
        slice: ``None`` for a one-parameter family, else how the landscape was cut (:data:`SLICE_LABEL`).
    """

    divergence: str
    minima: tuple[Minimum, ...]
    maxima: tuple[float, ...]
    slice: str | None = None

    def shares(self) -> dict[str, float]:
        """The share of initial angles whose flow ends in each of :data:`OUTCOMES` (sums to one)."""
        out = dict.fromkeys(OUTCOMES, 0.0)
        for m in self.minima:
            out[m.outcome] += m.share
        return out

    def collapsed_range(self) -> tuple[float, float]:
        """The collapsed share with every tied minimum (:attr:`Minimum.tied`) counted out, then in."""
        lo = float(sum(m.share for m in self.minima if m.outcome == "collapsed" and not m.tied))
        return lo, lo + float(sum(m.share for m in self.minima if "collapsed" in m.tied))

    @property
    def tied(self) -> float:
        """The share of initial angles whose flow ends in a minimum whose outcome is a tie."""
        return float(sum(m.share for m in self.minima if m.tied))

    @property
    def local(self) -> float:
        """The share of initial angles whose flow ends in a minimum that is not global."""
        return float(sum(m.share for m in self.minima if not m.is_global))

    @property
    def graded(self) -> float:
        """The busier mode's share at the end of the flow, averaged over the initial angles."""
        return float(sum(m.share * m.mode_share for m in self.minima))

    def basin_of(self, theta: float | np.ndarray) -> np.ndarray:
        """The index into :attr:`minima` of the basin each angle lies in (maxima themselves: -1)."""
        x = np.mod(np.asarray(theta, dtype=float) + math.pi, 2 * math.pi) - math.pi
        out = np.full(x.shape, -1, dtype=int)
        for i, m in enumerate(self.minima):
            if len(self.minima) == 1:
                out[:] = np.where(np.isclose(x, m.lo, rtol=0, atol=1e-15), -1, 0)
                break
            width = (m.hi - m.lo) % (2 * math.pi)
            off = (x - m.lo) % (2 * math.pi)
            out[(off > 0) & (off < width)] = i
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data: divergence, slice, minima, maxima, shares, local, graded."""
        return {"divergence": self.divergence, "slice": self.slice, "minima": [m.to_dict() for m in self.minima],
                "maxima": list(self.maxima), "shares": self.shares(), "local": self.local, "graded": self.graded}


def exact_basins(problem: Problem, div: str | Divergence, *, mapping: str | None = None, learner: str = "noisy",
                 points: int = 720, xtol: float = 1e-13, threshold: float = COLLAPSE_SHARE,
                 ratio: float = COLLAPSE_RATIO) -> Basins:
    """Every minimum of the exact landscape and its basin under the exact gradient flow (module docstring).

    Args:
        problem: a problem with a parametric family and modes.
        div: the divergence (state-action level, as f-VIM minimises it).
        mapping: the bandit's mapping (a family option), ``None``: the family's default.
        learner: the learner-noise reading (:data:`LEARNERS`).
        points: the bracketing grid on the circle (offset from 0 and pi, where symmetric problems have
            critical points); two critical points closer than ``2 pi / points`` would be missed.
        xtol: Brent's tolerance on each critical angle.
        threshold, ratio: :func:`outcome`'s collapse rule.

    Raises:
        FdivError: no sign change of the derivative (a flat landscape), an infinite objective, no modes.
    """
    if isinstance(points, bool) or int(points) < 8:
        raise FdivError(f"points: must be >= 8, got {points!r}")
    d = get_divergence(div)
    pb = with_learner(problem, learner)
    family = pb.family(mapping=mapping)
    lift, k0, label = landscape_slice(pb, family)
    n = int(points)
    require("points", float(n) * (family.dim + 4 * pb.mdp.n_states * pb.mdp.n_actions * (pb.mdp.horizon + 1)) * FLOAT,
            f"the basins on {n} angles")
    step = 2 * math.pi / n
    x = -math.pi + step * (np.arange(n) + 0.5 * (math.sqrt(5) - 1))  # irrational offset: no symmetric point

    def deriv(t: float | np.ndarray) -> np.ndarray:
        return gradient(pb, family, lift(t), d)[..., k0]

    g = deriv(x)
    s = np.sign(g)
    crit: list[tuple[float, str]] = []  # (angle, "min" | "max")
    for i in range(n):
        j = (i + 1) % n
        a, b = x[i], x[i] + step
        if s[i] == 0:
            prev = s[i - 1]
            if prev != s[j] and prev != 0 and s[j] != 0:
                crit.append((float(a), "min" if prev < 0 else "max"))
            continue
        if s[j] == 0 or s[i] == s[j]:
            continue
        r = brentq(lambda t: float(deriv(np.array([t]))[0]), a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
        crit.append((float(r), "min" if s[i] < 0 else "max"))
    if not any(c == "min" for _, c in crit):
        raise FdivError(f"basins: the {d.key} landscape has no sign change of its derivative on {n} angles")
    crit = [(float((t + math.pi) % (2 * math.pi) - math.pi), c) for t, c in crit]
    crit.sort()
    kinds = [c for _, c in crit]
    if any(kinds[i] == kinds[(i + 1) % len(kinds)] for i in range(len(kinds))):
        raise FdivError("basins: minima and maxima do not alternate (a critical point was missed)")
    mins = [t for t, c in crit if c == "min"]
    maxs = [t for t, c in crit if c == "max"]
    values = np.atleast_1d(objective(pb, family, lift(np.array(mins)), d))
    if not np.all(np.isfinite(values)):
        raise FdivError(f"basins: {d.key} is infinite at a minimum")
    best = float(np.min(values))
    order = [t for t, _ in crit]
    out = []
    for t, v in zip(mins, values):
        i = order.index(t)
        lo, hi = order[i - 1], order[(i + 1) % len(order)]
        width = (hi - lo) % (2 * math.pi) if len(mins) > 1 else 2 * math.pi
        o = outcome(pb, family.policy(lift(np.array([t])))[0], threshold=threshold, ratio=ratio)
        out.append(Minimum(t, lo, hi, width / (2 * math.pi), float(v), compare(v, best, SHARE).order != "greater",
                           o["outcome"], o["mode"], o["share"], o["interpolation"], o["margin"], o["tied"]))
    return Basins(d.key, tuple(out), tuple(maxs), label)


# ------------------------------------------------------------------ readings
#: The readings of the H3 basin study per problem; the first value of each choice is the default reading's.
#: ``mapping``: the bandit's angle-to-action mapping (abc: the appendix's literal order); ``learner``:
#: :data:`LEARNERS` (``softmax`` first: the appendix says the softmax is the executed distribution);
#: ``noise``: the control-noise model of the expert (and of a ``noisy`` learner); ``eps``: its level
#: (the paper fixes eps0 = 0.28 and eps1 = 0.14; the second value is a sensitivity reading).
H3_READINGS: dict[str, dict[str, tuple[Any, ...]]] = {
    "bandit": {"mapping": ("abc", "acb"), "learner": ("softmax", "noisy"), "noise": ("uniform", "uniform_other"),
               "eps": (0.28, 0.1)},
    "gridworld": {"learner": ("softmax", "noisy"), "noise": ("uniform", "uniform_other"), "eps": (0.14, 0.05)},
}

#: The divergences the study compares (RKL-, JS- and KL-VIM minimise them).
H3_DIVERGENCES = ("rkl", "js", "kl")


@dataclass(frozen=True)
class H3Claim:
    """One statement of the paper measured on the basins.

    Attributes:
        id: a stable id (the claims table's row prefix).
        where: where the paper says it.
        paper: the paper's words.
        rule: how it is decided from the basins.
        holds: ``holds({key: Basins}) -> True / False / None`` (``None``: a tie under :data:`SHARE`, or a
            minimum whose outcome ties could decide it either way: :func:`_over_ties`).
    """

    id: str
    where: str
    paper: str
    rule: str
    holds: Callable[[Mapping[str, Basins]], bool | None]


def _over_ties(rule: Callable[[Mapping[str, float]], bool | None]) -> Callable[[Mapping[str, Basins]], bool | None]:
    """A rule on the collapsed shares ``{key: share}``, decided over the ties of the outcome rule.

    A minimum whose outcome is tied (:attr:`Minimum.tied`) may count as collapsed or not: the rule is
    evaluated at every corner of the divergences' :meth:`Basins.collapsed_range` and holds (fails) only if
    it holds (fails) at every corner; otherwise it is a tie (``None``): the tie decided it."""
    def holds(b: Mapping[str, Basins]) -> bool | None:
        keys = list(b)
        ranges = [sorted(set(b[k].collapsed_range())) for k in keys]
        seen = {rule(dict(zip(keys, corner))) for corner in itertools.product(*ranges)}
        return seen.pop() if len(seen) == 1 else None
    return holds


#: The H3 statements, decided per reading from the exact basins.
H3_CLAIMS: dict[str, H3Claim] = {c.id: c for c in (
    H3Claim("h3-collapse", "section 6.1, Table 1 (c, d)",
            "RKL-VIM empirically produces policies that collapse to a single mode whereas JS and KL-VIM do not",
            "from a uniformly random initial angle the exact gradient flow of RKL ends collapsed with probability "
            "above 1/2, those of JS and KL with probability below 1/2 (margin: relative and absolute 1e-9)",
            _over_ties(lambda c: all_of([greater(c["rkl"], 0.5, SHARE), less(c["js"], 0.5, SHARE),
                                         less(c["kl"], 0.5, SHARE)]))),
    H3Claim("h3-collapse-more", "section 6.1, Table 1 caption",
            "the RKL policy tends to collapse to one of the demonstrator modes, whereas the other policies "
            "interpolate between the modes",
            "RKL's collapsed basin share exceeds JS's and KL's (margin: relative and absolute 1e-9)",
            _over_ties(lambda c: all_of([greater(c["rkl"], c[k], SHARE) for k in ("js", "kl")]))),
    H3Claim("h3-local-minima", "section 6.1, hypothesis H3",
            "the policy gradient optimization landscape for KL and JS with continuously parameterized policies "
            "is more susceptible to local minima, compared to RKL",
            "the share of initial angles whose flow ends in a minimum that is not global is larger for KL and "
            "for JS than for RKL (margin: relative and absolute 1e-9)",
            lambda b: all_of([greater(b[k].local, b["rkl"].local, SHARE) for k in ("kl", "js")])),
)}


def local_minima_outcomes(study: Mapping[str, Any], margins: Mapping[str, Margin] | None = None) -> list[Outcome]:
    """``h3-local-minima`` under every basin reading of ``study`` x every margin of :data:`LOCAL_MARGINS`.

    The rule: KL's and JS's local-minimum shares each exceed RKL's beyond the margin (a difference within
    it is a tie).  ``measured`` carries the shares and the differences ``kl - rkl``, ``js - rkl``."""
    margins = LOCAL_MARGINS if margins is None else margins
    out = []
    for name, m in margins.items():
        for row in study["rows"]:
            loc = {k: row["divergences"][k]["local"] for k in H3_DIVERGENCES}
            holds = all_of([greater(loc[k], loc["rkl"], m) for k in ("kl", "js")])
            out.append(Outcome.of(row["reading"] | {"margin": name}, row["default"] and name == next(iter(margins)),
                                  holds, {"local": loc, "kl_minus_rkl": loc["kl"] - loc["rkl"],
                                          "js_minus_rkl": loc["js"] - loc["rkl"]}))
    return out


def h3_both_outcomes(studies: Sequence[Mapping[str, Any]]) -> list[Outcome]:
    """H3's two halves at one reading: RKL's gradient flow collapses while JS's and KL's do not
    (``h3-collapse``) and KL and JS are more susceptible to local minima than RKL (``h3-local-minima``),
    per basin reading of each study (the first study's default is the default reading)."""
    out = []
    for j, st in enumerate(studies):
        by_id = {cid: c["outcomes"] for cid, c in st["claims"].items()}
        for i, row in enumerate(st["rows"]):
            col, loc = by_id["h3-collapse"][i], by_id["h3-local-minima"][i]
            holds = all_of([col["holds"] if not col.get("tie") else None, loc["holds"] if not loc.get("tie") else None])
            out.append(Outcome.of({"env": st["env"], **row["reading"]}, j == 0 and row["default"], holds,
                                  {"collapse": col["holds"], "local_minima": loc["holds"]}))
    return out


def _reading_problem(env: str, reading: Mapping[str, Any]) -> Problem:
    if env == "bandit":
        return bandit(float(reading["eps"]), noise=reading["noise"])
    if env == "gridworld":
        return gridworld(eps=float(reading["eps"]), noise=reading["noise"])
    raise FdivError(f"env: the H3 basin study knows bandit and gridworld, got {env!r}")


def h3_basin_study(env: str = "bandit", *, readings: Mapping[str, Sequence[Any]] | None = None,
                   points: int = 720, progress: Progress | None = None) -> dict[str, Any]:
    """The exact basins of RKL, JS and KL under every reading, and the verdict of every :data:`H3_CLAIMS`.

    Args:
        env: ``bandit`` or ``gridworld`` (its landscape is the one-dimensional slice :data:`SLICE_LABEL`).
        readings: the choices and their values (default :data:`H3_READINGS` ``[env]``; the first value of
            each is the default reading's).
        points: :func:`exact_basins`' bracketing grid.
        progress: ``progress(done, total, reading label)`` after each reading.

    Returns:
        ``{"env", "slice", "space": {choice: [values]}, "default": label, "rows": [{"reading", "label",
        "default", "divergences": {key: {"collapsed", "interpolating", "balanced", "local", "graded",
        "minima", "global_outcome", "borderline", "tied"}}}],
        "claims": {id: {"where", "paper", "rule", **verdict(...)}}, "outcome_rule": OUTCOME_RULE}``.
    """
    if env not in H3_READINGS:
        raise FdivError(f"env: the H3 basin study knows {', '.join(H3_READINGS)}, got {env!r}")
    space = dict(H3_READINGS[env] if readings is None else readings)
    combos = grid(**space)
    rows: list[dict[str, Any]] = []
    outs: dict[str, list[Outcome]] = {cid: [] for cid in H3_CLAIMS}
    slice_label = None
    for n, reading in enumerate(combos):
        pb = _reading_problem(env, reading)
        basins = {k: exact_basins(pb, k, mapping=reading.get("mapping"), learner=reading.get("learner", "noisy"),
                                  points=points) for k in H3_DIVERGENCES}
        slice_label = basins["rkl"].slice
        default = n == 0
        cells = {}
        for k, b in basins.items():
            glob = sorted({m.outcome for m in b.minima if m.is_global})
            cells[k] = {**b.shares(), "local": b.local, "graded": b.graded, "minima": len(b.minima),
                        "global_outcome": "/".join(glob),
                        "borderline": float(sum(m.share for m in b.minima if m.margin < BORDERLINE)),
                        "tied": b.tied}
        rows.append({"reading": dict(reading), "label": reading_label(reading), "default": default,
                     "divergences": cells})
        for cid, claim in H3_CLAIMS.items():
            outs[cid].append(Outcome.of(dict(reading), default, claim.holds(basins), cells))
        if progress is not None:
            progress(n + 1, len(combos), reading_label(reading))
    claims = {cid: {"where": c.where, "paper": c.paper, "rule": c.rule, **verdict(outs[cid])}
              for cid, c in H3_CLAIMS.items()}
    return {"env": env, "slice": slice_label, "space": {k: list(v) for k, v in space.items()},
            "default": rows[0]["label"], "rows": rows, "claims": claims, "outcome_rule": OUTCOME_RULE}


def basins_markdown(study: Mapping[str, Any], keys: Sequence[str] = H3_DIVERGENCES) -> str:
    """The study's basin table (collapsed / interpolating / balanced shares per divergence) and its verdicts."""
    space = list(study["space"])
    lines = [f"| {' | '.join(space)} | " + " | ".join(f"{k.upper()} c / i / b (local)" for k in keys) + " |",
             "|" + "---|" * (len(space) + len(keys))]
    for row in study["rows"]:
        vals = [str(row["reading"][c]) + (" *" if row["default"] and j == 0 else "") for j, c in enumerate(space)]
        cells = []
        for k in keys:
            c = row["divergences"][k]
            cells.append(" / ".join(f"{c[o]:.3f}" for o in OUTCOMES) + f" ({c['local']:.3f})"
                         + (" †" if c["borderline"] > 0 else "") + (" =" if c.get("tied", 0) > 0 else ""))
        lines.append("| " + " | ".join(vals + cells) + " |")
    lines.append("")
    lines.append("c / i / b: the share of initial angles whose exact gradient flow ends collapsed / interpolating / "
                 "balanced; (local): ends in a minimum that is not global; *: the default reading; †: a minimum "
                 f"within {BORDERLINE} of the outcome rule's boundary."
                 + (" =: a minimum whose outcome ties (a comparison of the rule within its margin, relative and "
                    "absolute 1e-9): it decides no verdict."
                    if any(c.get("tied", 0) > 0 for row in study["rows"] for c in row["divergences"].values()) else "")
                 + (f" Landscape: {study['slice']}." if study.get("slice") else ""))
    lines.append("")
    for cid, c in study["claims"].items():
        r = c["readings"]
        ties = f", {r['ties']} ties" if r.get("ties") else ""
        lines.append(f"* `{study['env']}` {cid}: **{c['verdict']}** ({r['holds']} of {r['total']} readings{ties})")
    return "\n".join(lines)


# ------------------------------------------------------------------ seeds
def h3_experiment(problem: Problem, *, algos: Sequence[str] = ("rkl-vim", "js-vim", "kl-vim"),
                  seeds: int = 20, iterations: int = 200, samples: int = 500, exact: bool = True,
                  mapping: str | None = None, lr: float = 0.5, vectorise: bool = True, learner: str = "noisy",
                  progress: Progress | None = None) -> dict[str, dict[str, Any]]:
    """Many seeds (each a random initial angle and its own samples) per algorithm: how many collapse.

    Exact f-VIM runs are vectorised over seeds (:func:`f_vim_exact_batch`, the
    same initial angles as the per-seed runs); ``vectorise=False`` loops.
    ``learner`` is the learner-noise reading (:func:`with_learner`; ``noisy``: the family as it is).

    Returns:
        ``{algo: {"collapsed": fraction, "collapsed_ci": Wilson 95% (lo, hi), "outcomes": {outcome:
        fraction}, "outcomes_ci": {outcome: (lo, hi)}, "mean_share": the busier mode's share averaged
        over the runs (the graded statistic), "mean_share_ci": its normal 95% interval, "modes": {mode:
        count}, "runs": n, "final": [{"seed", "collapsed", "outcome", "mode", "share", "divergences"}]}}``.
    """
    problem = with_learner(problem, learner)
    out: dict[str, dict[str, Any]] = {}
    dim = problem.family(mapping=mapping).dim
    S, A, T = problem.mdp.n_states, problem.mdp.n_actions, problem.mdp.horizon
    require("seeds, iterations", float(seeds) * (dim * (int(iterations) + 2) + 2 * T * S * A + 6 * S * A) * FLOAT
            + float(seeds) * len(algos) * 1024,
            f"{seeds} runs per algorithm ({len(algos)} algorithms) of {iterations} iterations")
    per = int(iterations)  # work units per algorithm: iterations (vectorised) or seeds x iterations
    total = len(algos) * per

    def tick(report: Progress, k: int, algo: str) -> Progress:
        return lambda done, of, _stage: report(k * per + round(done * per / max(of, 1)), total, algo)

    def kind(pi: np.ndarray) -> str | None:
        return None if problem.modes is None else outcome(problem, pi)["outcome"]

    for k, algo in enumerate(algos):
        runs = []
        if exact and algo in ("kl-vim", "rkl-vim", "js-vim") and vectorise:
            family = problem.family(mapping=mapping)
            inits = np.stack([np.random.default_rng(s).uniform(-math.pi, math.pi, size=family.dim)
                              for s in range(int(seeds))])
            final, _, _ = f_vim_exact_batch(problem, algo[:-4], inits, iterations=iterations, lr=lr, mapping=mapping,
                                            progress=None if progress is None else tick(progress, k, algo))
            for seed, th in enumerate(final):
                pi = family.policy(th)
                c, mode, share = problem.classify(pi)
                runs.append({"seed": seed, "collapsed": c, "outcome": kind(pi), "mode": mode if c else None,
                             "share": share, "divergences": divergence_values(problem, pi, CURVE)})
            out[algo] = _h3_summary(runs)
            continue
        for seed in range(int(seeds)):
            a = get_algorithm(algo)
            kw: dict[str, Any] = {"iterations": iterations, "samples": samples, "seed": seed, "exact": exact,
                                  "mapping": mapping, "lr": lr}
            r = train(problem, algo, **{o: v for o, v in kw.items() if o in a.options})
            if progress is not None:
                progress(k * per + round((seed + 1) * per / int(seeds)), total, algo)
            runs.append({"seed": seed, "collapsed": r.collapsed, "outcome": kind(r.final_policy), "mode": r.mode,
                         "share": r.share, "divergences": r.history[-1]["divergences"]})
        out[algo] = _h3_summary(runs)
    return out


def _h3_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    modes: dict[str, int] = {}
    for r in runs:
        if r["mode"]:
            modes[r["mode"]] = modes.get(r["mode"], 0) + 1
    labelled = [r["collapsed"] for r in runs if r["collapsed"] is not None]
    n = len(labelled)
    kinds = [r["outcome"] for r in runs if r.get("outcome") is not None]
    shares = np.array([r["share"] for r in runs if r["share"] is not None], dtype=float)
    if shares.size:
        half = 1.959963984540054 * float(np.std(shares, ddof=1)) / math.sqrt(shares.size) if shares.size > 1 \
            else math.inf
        mean = float(np.mean(shares))
        mean_ci: tuple[float, float] | None = (max(0.0, mean - half), min(1.0, mean + half))
    else:
        mean, mean_ci = None, None
    return {"collapsed": float(np.mean(labelled)) if labelled else None,
            "collapsed_ci": wilson_interval(sum(map(bool, labelled)), n) if labelled else None,
            "outcomes": {o: kinds.count(o) / len(kinds) for o in OUTCOMES} if kinds else None,
            "outcomes_ci": {o: wilson_interval(kinds.count(o), len(kinds)) for o in OUTCOMES} if kinds else None,
            "mean_share": mean, "mean_share_ci": mean_ci,
            "modes": modes, "runs": len(runs), "final": runs}
