"""H1 on the paper's environments: the control-noise sweep and its exact switch points, and the
gridworld's reading of Table 1 (b).

* :func:`sweep_bandit`: each divergence of A, B and M on a grid of eps0 (the control-noise figure's data);
* :func:`bandit_switch_points`: where the optimum of the class {A, B, M} changes, found by root
  finding, not read off a grid, for every registry divergence and every noise model;
* :func:`gridworld_reading`: the start actions of the gridworld's optima and the verdict of the paper's
  statement about them, computed by a rule written next to it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from ..divergences import Divergence, parse_divergences
from ..problems.bandit import bandit
from ..errors import FdivError
from ..analysis.evaluate import (
    LEVELS,
    ClassResult,
    SweepResult,
    divergence_table,
    evaluate_class,
    level_distributions,
    sweep_eps,
)
from ..occupancy import state_distribution
from ..policy import ProductClass, get_noise
from ..problems.record import Problem

__all__ = ["sweep_bandit", "SwitchPoints", "bandit_switch_points", "SWITCH_NOISES", "SWITCH_STEP", "SWITCH_TIE",
           "gridworld_reading", "switch_points_markdown", "GRIDWORLD_RULE", "BANDIT_DOMAIN"]


def sweep_bandit(eps: Sequence[float], *, divergences: str | Sequence[str | Divergence] | None = None,
                 noise: str = "uniform", level: str = "state_action") -> SweepResult:
    """Each divergence of A, B and M for every eps0 in ``eps``."""
    return sweep_eps(bandit(noise=noise), eps, divergences=divergences, level=level)


# ------------------------------------------------------------------ exact switch points
#: The noise models of the switch-point computation (every model of :mod:`tabular_fdiv.policy`).
SWITCH_NOISES = ("uniform", "uniform_other", "none")
#: The bandit's admissible eps0 (M = (eps0, eps0, 1 - 2 eps0) must be a distribution).
BANDIT_DOMAIN = (0.0, 0.5)
#: Step of the scan that brackets the switch points (plus points approaching either end to 1e-9).
SWITCH_STEP = 1e-3
#: Policies within this relative distance of the least value are tied (A and B are mirror images:
#: their values agree to rounding, far inside this; :data:`~tabular_fdiv.analysis.evaluate.TIE_RTOL`).
SWITCH_TIE = 1e-12


@dataclass(frozen=True)
class SwitchPoints:
    """The bandit's optimum as a piecewise-constant function of eps0, with exact switch points.

    Attributes:
        level: the level measured (``state_action``, ``trajectory`` or ``state``).
        policies: the class's policy names (A, B, M).
        step: the bracketing scan's step.
        result: ``{noise model: {divergence key: {"switch_points": [{"eps", "from", "to"}],
            "intervals": [{"lo", "hi", "optimum", "tied"}], "ends": [{"eps", "optimum", "tied"}]}}}``.
            ``intervals`` cover [0, 0.5] between consecutive switch points (the optimum on the open
            interval, ``tied`` every policy tied with it); ``ends`` give the optimum at eps0 = 0 and
            0.5 exactly, where values may be infinite or every policy tied.
    """

    level: str
    policies: tuple[str, ...]
    step: float
    result: dict[str, dict[str, dict[str, Any]]]

    def switch_points(self, noise: str, key: str) -> list[dict[str, Any]]:
        """The switch points of one divergence under one noise model, in increasing eps0."""
        return self.result[noise][key]["switch_points"]

    def intervals(self, noise: str, key: str) -> list[dict[str, Any]]:
        """The optimum on each interval between switch points."""
        return self.result[noise][key]["intervals"]

    def first(self, noise: str, key: str, policy: str = "M") -> float:
        """The least eps0 from which ``policy`` is optimal (the left end of its first interval); inf if never."""
        return next((iv["lo"] for iv in self.intervals(noise, key) if policy in iv["tied"]), math.inf)

    def share(self, noise: str, key: str, policy: str = "M") -> float:
        """The fraction of [0, 0.5] on which ``policy`` is optimal (tied included)."""
        lo, hi = BANDIT_DOMAIN
        return sum(iv["hi"] - iv["lo"] for iv in self.intervals(noise, key) if policy in iv["tied"]) / (hi - lo)

    def to_dict(self) -> dict[str, Any]:
        """``{"level", "domain", "policies", "step", "noise": {model: {key: {"switch_points", "intervals",
        "ends"}}}}``."""
        return {"level": self.level, "domain": list(BANDIT_DOMAIN), "policies": list(self.policies),
                "step": self.step, "noise": self.result}


def _bandit_values(eps: float, noise: str, divs: Sequence[Divergence], level: str) -> np.ndarray:
    """``values[k, n]``: divergence k of policy n of the bandit at ``eps`` (exact, the library's own path)."""
    b = bandit(float(eps), noise=noise)
    p, q = level_distributions(b.mdp, b.expert, b.policies.pi, level)
    table = divergence_table(p, q, divs)
    return np.stack([np.asarray(table[d.key], dtype=float) for d in divs])


def _tied(v: np.ndarray) -> tuple[int, ...]:
    """Indices of the minimisers of ``v`` (within :data:`SWITCH_TIE`; every infinite one if all are)."""
    best = float(np.min(v))
    if math.isinf(best):
        return tuple(int(i) for i in np.flatnonzero(np.isinf(v)))
    return tuple(int(i) for i in np.flatnonzero(v <= best + SWITCH_TIE * max(abs(best), 1.0)))


def _scan_points(step: float) -> np.ndarray:
    lo, hi = BANDIT_DOMAIN
    k = max(2, int(round((hi - lo) / step)))
    near = 10.0 ** -np.arange(4, 10)
    pts = np.concatenate([np.linspace(lo, hi, k + 1)[1:-1], lo + near, hi - near])
    return np.unique(np.round(pts, 15))


def _root(f: Any, better: Any, pts: np.ndarray, i: int) -> float | None:
    """The crossing of ``f = D(new) - D(old)`` between ``pts[i]`` (old optimal) and ``pts[i + 1]`` (new optimal).

    Brent's method on ``f`` where both bracket values are finite and of opposite sign (widened by a
    scan point on either side where ``pts[i]`` or ``pts[i + 1]`` is a near-tie); bisection on
    ``better(e)`` (new strictly better than old) where a value is infinite.  ``None`` where ``f``
    keeps its sign over the widened bracket (a tie at a scan point, not a crossing).
    """
    j, k = i, i + 1
    while j > 0 and not f(pts[j]) > 0 and not math.isnan(f(pts[j])):
        j -= 1
    while k < pts.size - 1 and not f(pts[k]) < 0 and not math.isnan(f(pts[k])):
        k += 1
    a, b = float(pts[j]), float(pts[k])
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if math.isfinite(fa) and math.isfinite(fb):
        if not fa > 0 > fb:
            return None
        return float(brentq(f, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500))
    while b - a > 1e-15:
        m = 0.5 * (a + b)
        if better(m):
            b = m
        else:
            a = m
    return 0.5 * (a + b)


def bandit_switch_points(divergences: str | Sequence[str | Divergence] | None = None, *,
                         noises: str | Sequence[str] | None = None, level: str = "state_action",
                         step: float = SWITCH_STEP) -> SwitchPoints:
    """Exact switch points of the bandit's optimum over eps0 in [0, 0.5], per noise model and divergence.

    Each divergence of A, B and M is a smooth function of eps0 on the open interval (0, 0.5) (the
    supports of the expert, A, B and M change only at the ends).  A scan of step ``step`` (plus points
    approaching either end to 1e-9) finds where the optimum changes; between two scan points with
    different optima the switch point is the root of ``D(new) - D(old)`` by Brent's method
    (``scipy.optimize.brentq``, to about 1e-15 in eps0).  Two switches closer than ``step`` would be
    missed; the tests compare with a scan of step 1e-4.

    Levels: on the bandit (one state, T = 1) the trajectory distribution is the state-action one, so
    ``trajectory`` gives the same switch points as ``state_action``; ``state`` compares one state
    distribution shared by every policy, so every policy ties everywhere and there are no switch points.

    Args:
        divergences: registry names (default all).
        noises: noise models (default :data:`SWITCH_NOISES`, every model).
        level: one of :data:`~tabular_fdiv.analysis.evaluate.LEVELS`.
        step: the bracketing scan's step, in (0, 0.05].
    """
    divs = parse_divergences(divergences)
    if level not in LEVELS:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(LEVELS)})")
    if isinstance(step, bool) or not (isinstance(step, (int, float)) and 0 < float(step) <= 0.05):
        raise FdivError(f"step: must lie in (0, 0.05], got {step!r}")
    models = list(SWITCH_NOISES) if noises is None else ([noises] if isinstance(noises, str) else list(noises))
    models = list(dict.fromkeys(get_noise(m).name for m in models))
    if not models:
        raise FdivError("noises: at least one noise model is needed")
    names = bandit().policies.names
    pts = _scan_points(float(step))
    lo, hi = BANDIT_DOMAIN
    result: dict[str, dict[str, dict[str, Any]]] = {}
    for model in models:
        scan = np.stack([_bandit_values(e, model, divs, level) for e in pts], axis=1)  # (k, points, n)
        result[model] = {}
        for k, d in enumerate(divs):
            def values(e: float, _d: Divergence = d) -> np.ndarray:
                return _bandit_values(e, model, [_d], level)[0]

            reps = [_tied(scan[k, j])[0] for j in range(pts.size)]
            switches: list[dict[str, Any]] = []
            for j in range(pts.size - 1):
                old, new = reps[j], reps[j + 1]
                if old == new:
                    continue

                def f(e: float, _o: int = old, _n: int = new) -> float:
                    v = values(e)
                    with np.errstate(invalid="ignore"):
                        return float(v[_n] - v[_o])

                def better(e: float, _o: int = old, _n: int = new) -> bool:
                    v = values(e)
                    return bool(v[_n] < v[_o])

                root = _root(f, better, pts, j)
                if root is not None:
                    switches.append({"eps": root, "from": names[old], "to": names[new]})
            bounds = [lo] + [s["eps"] for s in switches] + [hi]
            intervals = []
            for a, b in zip(bounds[:-1], bounds[1:]):
                t = _tied(values(0.5 * (a + b)))
                intervals.append({"lo": a, "hi": b, "optimum": names[t[0]], "tied": [names[i] for i in t]})
            ends = []
            for e in (lo, hi):
                t = _tied(values(e))
                ends.append({"eps": e, "optimum": names[t[0]], "tied": [names[i] for i in t]})
            result[model][d.key] = {"switch_points": switches, "intervals": intervals, "ends": ends}
    return SwitchPoints(level, tuple(names), float(step), result)


def switch_points_markdown(sp: SwitchPoints, keys: Sequence[str] | None = None, digits: int = 6) -> str:
    """A markdown table: a row per divergence, a column per noise model, each cell the optimum per interval."""
    models = list(sp.result)
    keys = list(keys or next(iter(sp.result.values())))
    lines = ["| divergence | " + " | ".join(models) + " |", "|---|" + "---|" * len(models)]
    for key in keys:
        cells = []
        for m in models:
            ivs = sp.intervals(m, key)
            parts = [_label(ivs[0])]
            for s, iv in zip(sp.switch_points(m, key), ivs[1:]):
                parts.append(f"{s['eps']:.{digits}f}")
                parts.append(_label(iv))
            cells.append(" · ".join(parts) if len(parts) > 1 else f"{parts[0]} everywhere")
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _label(iv: dict[str, Any]) -> str:
    tied = [n for n in iv["tied"] if n != iv["optimum"]]
    return iv["optimum"] + (f" (= {', '.join(tied)})" if tied and iv["tied"] != ["A", "B"] else "")


# ------------------------------------------------------------------ gridworld reading
#: The paper's statement (Table 1 (b), section 6.1) and the rule that decides it from the start actions.
GRIDWORLD_RULE = ("holds iff RKL's optimum starts with a side move (left or right) and JS's and KL's "
                  "optima start 'up' into the centre cell; partly iff the labels match (RKL left or right, "
                  "JS and KL up) but 'up' does not enter the centre (it follows the other mode); "
                  "otherwise does not hold")


def gridworld_reading(problem: Problem, result: ClassResult | None = None) -> dict[str, Any]:
    """Start actions of the rkl, js and kl optima of a gridworld and the verdict of Table 1 (b).

    The paper: "RKL's optimum goes Right (one mode); JS and KL go Up (interpolate through the
    centre)".  Rule (:data:`GRIDWORLD_RULE`): *holds* iff RKL's start action is a side move (left
    or right) and JS's and KL's start actions are ``up`` and ``up`` enters the centre cell (the most
    likely next cell of ``up`` at the start is ``problem.layout.centre``); *partly* iff only the
    labels match; *does not hold* otherwise.

    Args:
        problem: a gridworld (a problem with a layout, a start and a centre).
        result: its :func:`~tabular_fdiv.analysis.evaluate.evaluate_class` for rkl, js, kl (computed if absent).

    Returns:
        ``{"start_actions": {key: action}, "enters_centre": {key: bool}, "centre_mass": {key: float},
        "expert_centre_mass", "labels_match", "through_centre", "verdict", "rule", "optima": {key: name}}``.
    """
    layout = problem.layout
    if layout is None or layout.start is None or layout.centre is None:
        raise FdivError("problem: the gridworld reading needs a grid layout with a start and a centre")
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise FdivError("policy class: the gridworld reading needs a per-state class (one option per state)")
    keys = ("rkl", "js", "kl")
    r = result if result is not None else evaluate_class(problem, divergences=",".join(keys))
    mdp, start, mid = problem.mdp, layout.start, layout.centre
    starts = {k: mdp.actions[pc.choices(r.optimal[k])[start]] for k in keys}
    enters = {k: int(np.argmax(mdp.P[start, mdp.actions.index(a)])) == mid for k, a in starts.items()}
    centre = {k: float(state_distribution(mdp, problem.policies.pi[r.optimal[k]])[mid]) for k in keys}
    labels = starts["rkl"] in ("left", "right") and starts["js"] == "up" and starts["kl"] == "up"
    through = labels and enters["js"] and enters["kl"] and not enters["rkl"]
    verdict = "holds" if through else ("partly" if labels else "does not hold")
    return {"start_actions": starts, "enters_centre": enters, "centre_mass": centre,
            "expert_centre_mass": float(state_distribution(mdp, problem.expert)[mid]),
            "labels_match": labels, "through_centre": through, "verdict": verdict, "rule": GRIDWORLD_RULE,
            "optima": {k: pc.name_of(int(r.optimal[k])) for k in keys}}
