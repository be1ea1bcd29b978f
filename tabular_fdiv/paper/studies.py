"""Studies: each of the paper's claims evaluated under every reading of the choices it leaves open.

Each study returns one :class:`~tabular_fdiv.paper.readings.Outcome` per reading (the first is the
default, the most literal reading of the paper, as the repository's defaults encode it); the claims
table's verdicts come from :func:`~tabular_fdiv.paper.readings.verdict` over them.  Readings and their
spaces:

* ``h1-bandit``: control-noise model (``uniform``: eps spread over every action; ``uniform_other``:
  over the other actions) x level (state-action, trajectory); the paper's eps0 = 0.28.
* ``h1-gridworld``: layout (S and T in the middle column, or in opposite corners) x horizon (6, 4, 8, 10)
  x slip model (random, perpendicular, stay) x control-noise model, with the expert's action at the
  centre ``up`` and its last step into T, and at the default of the rest: the three other centre
  actions and the last step ``up`` (the expert's action in the cells it steps into T from, which the
  paper's figure leaves open) (52 readings; ``quick``: a declared sample of 5).
* ``control-noise``: control-noise model (uniform, uniform_other, none) x the share of [0, 0.5] that
  "strongly prefers" means (0.9, 0.75, 0.5), exact switch points.
* ``dagger-counterexample``: DAgger's objective (its log-loss, the appendix's literal objective and the
  default; the TV surrogate ``T E[TV]`` of the appendix's argument; the true trajectory TV) x instance
  (the track with the staying learner's wobble 0.5, and the wobble found by the search).
* ``intro-bc-crashes``, ``js-covers-modes``: the cartoon's expert spread (0.15, 0.1, 0.25) x learner
  width (0.35, 0.25, 0.5).

Every comparison in a rule goes through :mod:`tabular_fdiv.margins` (exact quantities: relative 1e-9);
a rule that comes out a tie gives a tied :class:`~tabular_fdiv.paper.readings.Outcome`, which decides nothing.
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Any

from dataclasses import replace

import numpy as np

from ..errors import FdivError
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..analysis.evaluate import evaluate_class
from ..margins import Margin, all_of, argmin, compare, greater, less
from ..policy import get_noise
from ..problems.record import Problem
from .readings import Outcome, grid

__all__ = ["h1_bandit_study", "h1_gridworld_study", "control_noise_study", "dagger_study", "dagger_markdown",
           "steering_study", "js_covering_study", "cartoon_fits", "CARTOON_READINGS", "FIT", "with_last_step",
           "CROSSING", "STRONG_SHARES", "CRASH_LEVEL",
           "GRIDWORLD_LAYOUTS", "GRIDWORLD_QUICK_SAMPLE", "LAST_STEPS"]

#: The gridworld layouts read: S and T in the middle column (the paper's cartoon), or in opposite corners.
GRIDWORLD_LAYOUTS = {"centre": ((2, 1), (0, 1)), "corner": ((2, 0), (0, 2))}
#: The readings a quick run evaluates (declared, not drawn): the default and one change of each choice.
GRIDWORLD_QUICK_SAMPLE: tuple[dict[str, Any], ...] = (
    {}, {"layout": "corner"}, {"horizon": 8}, {"centre_action": "left"}, {"last_step": "up"})
#: The expert's last step (in the cells from which its mode paths enter T): ``into T`` (the factory's) or ``up``.
LAST_STEPS = ("into T", "up")


def h1_bandit_study(eps0: float = 0.28) -> list[Outcome]:
    """RKL's optimum collapses (A or B) while JS's and KL's pick M, per noise model and level.

    Each optimum is the set tied for the least value under the exact margin (:func:`~tabular_fdiv.margins.argmin`);
    the rule holds iff RKL's set lies in {A, B} and JS's and KL's are {M}."""
    out = []
    for r in grid(noise=["uniform", "uniform_other"], level=["state_action", "trajectory"]):
        b = bandit(eps=eps0, noise=r["noise"])
        res = evaluate_class(b, level=r["level"], divergences="rkl,js,kl", keep_values=True)
        values = res.values
        assert values is not None  # keep_values=True keeps every value
        best = {k: [res.names[i] for i in argmin(values[k])] for k in ("rkl", "js", "kl")}
        holds = set(best["rkl"]) <= {"A", "B"} and best["js"] == ["M"] and best["kl"] == ["M"]
        out.append(Outcome(r, r == {"noise": "uniform", "level": "state_action"}, holds,
                           {"optimum": {k: "=".join(v) for k, v in best.items()}}))
    return out


def with_last_step(problem: Problem, last_step: str = "into T") -> Problem:
    """The gridworld with the expert's last step read as ``last_step`` (:data:`LAST_STEPS`).

    ``into T`` returns the problem as built; ``up`` replaces the expert's chosen action by ``up`` in every
    cell from which its chosen move enters T (executed under the problem's own control noise), nothing else.
    """
    if last_step not in LAST_STEPS:
        raise ValueError(f"last_step: unknown reading {last_step!r} (known: {', '.join(LAST_STEPS)})")
    if last_step == "into T":
        return problem
    layout, spec = problem.layout, problem.class_spec
    if layout is None or spec is None:
        raise FdivError("problem: the last-step reading needs a gridworld (a grid layout and a class spec)")
    mdp, expert = problem.mdp, np.array(problem.expert, dtype=float)
    terminal = next(s for s, m in layout.marks.items() if m == "T")
    noise, eps = get_noise(spec.noise), spec.eps
    up = mdp.actions.index("up")
    for s in range(mdp.n_states):
        if s == terminal:
            continue
        a = int(np.argmax(expert[s]))
        if int(np.argmax(mdp.P[s, a])) == terminal and a != up:
            expert[s] = noise(np.eye(mdp.n_actions)[[up]], eps)[0]
    return replace(problem, expert=expert)


def h1_gridworld_study(quick: bool = False, progress: Callable[[int, int], None] | None = None) -> list[Outcome]:
    """Table 1 (b) by :func:`~tabular_fdiv.paper.h1.gridworld_reading`'s rule, per reading of the gridworld."""
    from .h1 import gridworld_reading

    space = [r | {"centre_action": "up", "last_step": "into T"} for r in grid(
        layout=list(GRIDWORLD_LAYOUTS), horizon=[6, 4, 8, 10], slip=["random", "perpendicular", "stay"],
        noise=["uniform", "uniform_other"])]
    default = space[0]
    space += [default | {"centre_action": a} for a in ("left", "right", "down")]  # declared: at the default only
    space += [default | {"last_step": "up"}]
    if quick:
        space = [default | change for change in GRIDWORLD_QUICK_SAMPLE]
    out = []
    for i, r in enumerate(space):
        start, terminal = GRIDWORLD_LAYOUTS[r["layout"]]
        g = gridworld(horizon=r["horizon"], transition_noise=r["slip"], noise=r["noise"], start=start,
                      terminal=terminal, expert_centre_action=r["centre_action"])
        gr = gridworld_reading(with_last_step(g, r["last_step"]))
        out.append(Outcome(r, r == default, gr["verdict"] == "holds",
                           {"start_actions": gr["start_actions"], "centre_mass": gr["centre_mass"],
                            "labels_match": gr["labels_match"], "optima": gr["optima"]}))
        if progress is not None:
            progress(i + 1, len(space))
    return out


#: What "strongly prefers" reads as: the share of eps0 in [0, 0.5] on which the preferred policy is optimal
#: (the first, 0.9, is the default reading's; the others show the threshold's effect).
STRONG_SHARES = (0.9, 0.75, 0.5)
#: Margin of the switch points and shares (exact by root finding to about 1e-15 in eps0).
CROSSING = Margin(rel=1e-9, abs=1e-12, why="exact switch points: relative 1e-9, absolute 1e-12")


def control_noise_study(switch_points: Any) -> list[Outcome]:
    """The control-noise statement per noise model and threshold of "strongly prefers".

    The paper: "RKL strongly prefers A (except at high control noise), KL strongly prefers M, JS between".
    Rule at threshold ``t`` (each comparison by :data:`CROSSING`): M becomes optimal first for KL, then JS,
    then RKL (strictly); KL picks M on more than ``t`` of [0, 0.5]; RKL picks A (or its mirror B) on more than
    ``t`` of it; and the exception exists: RKL leaves A for M at some eps0 below 0.5 (the clause "except at
    high control noise").

    Args:
        switch_points: :class:`~tabular_fdiv.paper.h1.SwitchPoints` of rkl, js, kl (exact, per noise model).
    """
    out = []
    for noise in switch_points.result:
        first = {k: switch_points.first(noise, k) for k in ("rkl", "js", "kl")}
        kl_m = switch_points.share(noise, "kl")
        rkl_a = max(switch_points.share(noise, "rkl", "A"), switch_points.share(noise, "rkl", "B"))
        for t in STRONG_SHARES:
            parts = {"order": all_of([less(first["kl"], first["js"], CROSSING),
                                      less(first["js"], first["rkl"], CROSSING)]),
                     "kl_strongly_M": greater(kl_m, t, CROSSING), "rkl_strongly_A": greater(rkl_a, t, CROSSING),
                     "rkl_leaves_A_at_high_noise": less(first["rkl"], 0.5, CROSSING)}
            out.append(Outcome.of({"noise": noise, "strongly": t}, noise == "uniform" and t == STRONG_SHARES[0],
                                  all_of(parts.values()),
                                  {"first_eps_M": first, "kl_share_M": kl_m, "rkl_share_A": rkl_a, "parts": parts}))
    return out


def dagger_study(default: Any, search: Any) -> list[Outcome]:
    """DAgger's objective prefers the learner that leaves the track while trajectory RKL prefers the one that stays.

    Args:
        default: the appendix's instance (:func:`~tabular_fdiv.paper.experiments.dagger_counterexample`).
        search: :func:`~tabular_fdiv.paper.experiments.dagger_search` (its instance, where one was found).
    """
    instances = {f"appendix (wobble {default.params['sloppy_wobble']:g})": default}
    if search.example is not None:
        instances[f"searched (wobble {search.wobble:.4f})"] = search.example
    out = []
    for (name, ex), objective in ((i, o) for i in instances.items()
                                  for o in ("log_loss", "surrogate_tv", "trajectory_tv")):
        obj = ex.objectives()
        p = {k: less(v["leaves"], v["stays"]) for k, v in obj.items()}  # None: the two learners tie
        holds = all_of([p[objective], greater(obj["trajectory_rkl"]["leaves"], obj["trajectory_rkl"]["stays"])])
        out.append(Outcome.of({"objective": objective, "instance": name},
                              objective == "log_loss" and ex is default, holds, {"prefers_leaving": p}))
    return out


def dagger_markdown(default: Any = None, search: Any = None) -> str:
    """The README's DAgger table: every objective for the learner that leaves and the one that stays, at the
    default wobble and at the searched one, the search's window, and the verdict over :func:`dagger_study`."""
    from .experiments import DAGGER_OBJECTIVES, dagger_counterexample, dagger_search
    from .readings import verdict

    default = dagger_counterexample() if default is None else default
    search = dagger_search() if search is None else search
    names = {"log_loss": "DAgger's log-loss `E_{s~rho_pi} E_{a~pi*}[−log pi(a\\|s)]`, what DAgger minimises",
             "surrogate_tv": "its TV surrogate `T E_{s~rho_pi}[TV(pi*, pi)]`",
             "trajectory_tv": "trajectory TV (exact, by enumeration)", "trajectory_rkl": "trajectory RKL"}
    cols = [(f"w = {default.params['sloppy_wobble']:g}", default)]
    if search.example is not None:
        cols.append((f"w = {search.wobble:.4f} (found)", search.example))

    def cell(v: dict[str, float]) -> str:
        a, b = f"{v['leaves']:.3f}", f"{v['stays']:.3f}"
        order = compare(v["leaves"], v["stays"]).order
        if order == "less":
            return f"**{a}** vs {b}"
        return f"{a} vs **{b}**" if order == "greater" else f"{a} vs {b} (tie)"

    lines = ["| objective | " + " | ".join(c for c, _ in cols) + " |", "|---|" + "---|" * len(cols)]
    for k in DAGGER_OBJECTIVES:
        lines.append(f"| {names[k]} | " + " | ".join(cell(ex.objectives()[k]) for _, ex in cols) + " |")
    lines.append("")
    lines.append("Leaves vs stays; bold: the learner the objective prefers (the smaller value).")
    if search.window is not None:
        lo, hi = search.window
        lines.append(f"The search: the log-loss prefers leaving while trajectory RKL prefers staying exactly for "
                     f"w in [{lo:.4f}, {hi:.4f}].")
    else:
        lines.append("The search found no wobble where the log-loss prefers leaving while trajectory RKL prefers "
                     "staying.")
    v = verdict(dagger_study(default, search))
    where = "; ".join(v["where"]) or "none"
    ties = f", {v['readings']['ties']} ties" if v["readings"]["ties"] else ""
    lines += ["", (f"Verdict: **{v['verdict']}** ({v['readings']['holds']} of {v['readings']['total']} readings{ties}: "
                   f"{where}; default: {v['default']}).")]
    return "\n".join(lines) + "\n"


#: The crash probability above which a fit "crashes into the obstacle" (a declared level, not the paper's).
CRASH_LEVEL = 0.3
#: The cartoon's readings: the expert's spread and the learner's width (the first of each is the default's).
CARTOON_READINGS = {"spread": (0.15, 0.1, 0.25), "width": (0.35, 0.25, 0.5)}
#: Margin of the cartoon's fitted quantities: they are computed to the fit's tolerance (``xatol`` 1e-9 in the
#: mean), far above rounding; a relative 1e-6 separates a real difference from two fits that sit alike.
FIT = Margin(rel=1e-6, abs=1e-9, why="fitted to xatol 1e-9 in the mean: relative 1e-6, absolute 1e-9")


def cartoon_fits() -> dict[tuple[float, float], Any]:
    """The cartoon's fits at every reading of :data:`CARTOON_READINGS`, ``{(spread, width): SteeringFit}``."""
    from .experiments import steering_fits

    return {(r["spread"], r["width"]): steering_fits(("rkl", "js", "kl"), spread=r["spread"], width=r["width"])
            for r in grid(**CARTOON_READINGS)}


def _cartoon(fits: dict | None = None) -> list[tuple[dict[str, Any], bool, Any]]:
    from .experiments import steering_fits

    out = []
    for r in grid(**CARTOON_READINGS):
        key = (r["spread"], r["width"])
        st = fits[key] if fits and key in fits else steering_fits(("rkl", "js", "kl"), spread=r["spread"],
                                                                   width=r["width"])
        out.append((r, r == {"spread": 0.15, "width": 0.35}, st))
    return out


def steering_study(fits: dict | None = None) -> list[Outcome]:
    """Behaviour cloning (KL) crashes (more than :data:`CRASH_LEVEL` on the obstacle) and RKL less than KL, per
    cartoon reading; both comparisons with the margin :data:`FIT` (fits that crash alike tie)."""
    out = []
    for r, default, st in _cartoon(fits):
        parts = {"kl_crashes": greater(st.crash["kl"], CRASH_LEVEL, FIT),
                 "rkl_below_kl": less(st.crash["rkl"], st.crash["kl"], FIT)}
        out.append(Outcome.of(r, default, all_of(parts.values()),
                              {"crash": {k: float(v) for k, v in st.crash.items()}, "parts": parts}))
    return out


def js_covering_study(fits: dict | None = None) -> list[Outcome]:
    """Section 1 and Fig. 2: "both JS and KL divergence exhibit a mode-covering behavior", on the cartoon fit.

    Rule per reading (margin :data:`FIT`): JS's fit covers the modes like KL's: its mean lies nearer the
    obstacle (0) than either mode (``|mu_js| < modes / 2``) and it crashes (more than :data:`CRASH_LEVEL`
    on the obstacle), as KL's does there."""
    out = []
    for r, default, st in _cartoon(fits):
        half = 0.5 * 0.6  # the cartoon's modes sit at +-0.6
        parts = {"js_mean_between": less(abs(st.means["js"]), half, FIT),
                 "js_crashes": greater(st.crash["js"], CRASH_LEVEL, FIT),
                 "kl_crashes": greater(st.crash["kl"], CRASH_LEVEL, FIT)}
        out.append(Outcome.of(r, default, all_of(parts.values()),
                              {"mean": {k: float(v) for k, v in st.means.items()},
                               "crash": {k: float(v) for k, v in st.crash.items()}, "parts": parts}))
    return out


def finite(x: float) -> bool:
    """Whether ``x`` is a finite number."""
    return isinstance(x, (int, float)) and math.isfinite(x)


if __name__ == "__main__":  # python -m tabular_fdiv.paper.studies dagger: the README's DAgger block
    import sys

    if sys.argv[1:] != ["dagger"]:
        raise SystemExit("usage: python -m tabular_fdiv.paper.studies dagger")
    print(dagger_markdown(), end="")
