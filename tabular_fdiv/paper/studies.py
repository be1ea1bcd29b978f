"""Studies: each of the paper's claims evaluated under every reading of the choices it leaves open.

Each study returns one :class:`~tabular_fdiv.paper.readings.Outcome` per reading (the first is the
default, the most literal reading of the paper, as the repository's defaults encode it); the claims
table's verdicts come from :func:`~tabular_fdiv.paper.readings.verdict` over them.  Readings and their
spaces:

* ``h1-bandit``: control-noise model (``uniform``: eps spread over every action; ``uniform_other``:
  over the other actions) x level (state-action, trajectory); the paper's eps0 = 0.28.
* ``h1-gridworld``: layout (S and T in the middle column, or in opposite corners) x horizon (6, 4, 8, 10)
  x slip model (random, perpendicular, stay) x control-noise model, with the expert's action at the
  centre ``up``, and the three other centre actions at the default of the rest (51 readings; ``quick``:
  a declared sample of 4).
* ``control-noise``: control-noise model (uniform, uniform_other, none), exact switch points.
* ``dagger-counterexample``: DAgger's objective (the TV surrogate ``T E[TV]`` of the appendix's
  argument, DAgger's log-loss, the true trajectory TV) x instance (the track with the staying learner's
  wobble 0.5, and the wobble found by the search where the log-loss prefers leaving).
* ``intro-bc-crashes``: the cartoon's expert spread (0.15, 0.1, 0.25) x learner width (0.35, 0.25, 0.5).
"""

from __future__ import annotations

from collections.abc import Callable
import math
from typing import Any

from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..analysis.evaluate import evaluate_class
from .readings import Outcome, grid

__all__ = ["h1_bandit_study", "h1_gridworld_study", "control_noise_study", "dagger_study", "dagger_markdown",
           "steering_study",
           "GRIDWORLD_LAYOUTS", "GRIDWORLD_QUICK_SAMPLE"]

#: The gridworld layouts read: S and T in the middle column (the paper's cartoon), or in opposite corners.
GRIDWORLD_LAYOUTS = {"centre": ((2, 1), (0, 1)), "corner": ((2, 0), (0, 2))}
#: The readings a quick run evaluates (declared, not drawn): the default and one change of each choice.
GRIDWORLD_QUICK_SAMPLE = ({}, {"layout": "corner"}, {"horizon": 8}, {"centre_action": "left"})


def h1_bandit_study(eps0: float = 0.28) -> list[Outcome]:
    """RKL's optimum collapses (A or B) while JS's and KL's pick M, per noise model and level."""
    out = []
    for r in grid(noise=["uniform", "uniform_other"], level=["state_action", "trajectory"]):
        b = bandit(eps=eps0, noise=r["noise"])
        res = evaluate_class(b, level=r["level"], divergences="rkl,js,kl")
        best = {k: res.names[res.optimal[k]] for k in ("rkl", "js", "kl")}
        holds = best["rkl"] in ("A", "B") and best["js"] == "M" and best["kl"] == "M"
        out.append(Outcome(r, r == {"noise": "uniform", "level": "state_action"}, holds, {"optimum": best}))
    return out


def h1_gridworld_study(quick: bool = False, progress: Callable[[int, int], None] | None = None) -> list[Outcome]:
    """Table 1 (b) by :func:`~tabular_fdiv.paper.h1.gridworld_reading`'s rule, per reading of the gridworld."""
    from .h1 import gridworld_reading

    space = [r | {"centre_action": "up"} for r in grid(
        layout=list(GRIDWORLD_LAYOUTS), horizon=[6, 4, 8, 10], slip=["random", "perpendicular", "stay"],
        noise=["uniform", "uniform_other"])]
    default = space[0]
    space += [default | {"centre_action": a} for a in ("left", "right", "down")]  # declared: at the default only
    if quick:
        space = [default | change for change in GRIDWORLD_QUICK_SAMPLE]
    out = []
    for i, r in enumerate(space):
        start, terminal = GRIDWORLD_LAYOUTS[r["layout"]]
        g = gridworld(horizon=r["horizon"], transition_noise=r["slip"], noise=r["noise"], start=start,
                      terminal=terminal, expert_centre_action=r["centre_action"])
        gr = gridworld_reading(g)
        out.append(Outcome(r, r == default, gr["verdict"] == "holds",
                           {"start_actions": gr["start_actions"], "centre_mass": gr["centre_mass"],
                            "labels_match": gr["labels_match"]}))
        if progress is not None:
            progress(i + 1, len(space))
    return out


def control_noise_study(switch_points: Any) -> list[Outcome]:
    """M becomes optimal first for KL, then JS, then RKL, and KL picks M on more than 90% of [0, 0.5].

    Args:
        switch_points: :class:`~tabular_fdiv.paper.h1.SwitchPoints` of rkl, js, kl (exact, per noise model).
    """
    out = []
    for noise in switch_points.result:
        first = {k: switch_points.first(noise, k) for k in ("rkl", "js", "kl")}
        share = switch_points.share(noise, "kl")
        holds = first["kl"] <= first["js"] <= first["rkl"] and share > 0.9
        out.append(Outcome({"noise": noise}, noise == "uniform", holds,
                           {"first_eps_M": first, "kl_share_M": share}))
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
                                  for o in ("surrogate_tv", "log_loss", "trajectory_tv")):
        p = ex.prefers_leaving()
        holds = bool(p[objective] and not p["trajectory_rkl"])
        out.append(Outcome({"objective": objective, "instance": name},
                           objective == "surrogate_tv" and ex is default, holds, {"prefers_leaving": p}))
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
        return f"**{a}** vs {b}" if v["leaves"] < v["stays"] else f"{a} vs **{b}**"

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
    lines += ["", f"Verdict: **{v['verdict']}** ({v['readings']['holds']} of {v['readings']['total']} readings: "
                  f"{where}; default: {v['default']})."]
    return "\n".join(lines) + "\n"


def steering_study() -> list[Outcome]:
    """Behaviour cloning (KL) puts more than 30% on the obstacle and RKL less than KL, per cartoon reading."""
    from .experiments import steering_fits

    out = []
    for r in grid(spread=[0.15, 0.1, 0.25], width=[0.35, 0.25, 0.5]):
        st = steering_fits(("rkl", "js", "kl"), spread=r["spread"], width=r["width"])
        holds = st.crash["kl"] > 0.3 and st.crash["rkl"] < st.crash["kl"]
        out.append(Outcome(r, r == {"spread": 0.15, "width": 0.35}, holds,
                           {"crash": {k: round(v, 4) for k, v in st.crash.items()}}))
    return out


def finite(x: float) -> bool:
    """Whether ``x`` is a finite number."""
    return isinstance(x, (int, float)) and math.isfinite(x)


if __name__ == "__main__":  # python -m tabular_fdiv.paper.studies dagger: the README's DAgger block
    import sys

    if sys.argv[1:] != ["dagger"]:
        raise SystemExit("usage: python -m tabular_fdiv.paper.studies dagger")
    print(dagger_markdown(), end="")
