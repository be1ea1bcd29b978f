"""``fdiv reproduce``: every experiment behind the paper's tables and figures, and a claims report.

:func:`run_experiments` computes everything (nothing is computed inside the
plots); :func:`write_figures` draws and saves each figure as PNG and PDF;
:func:`claims` compares each measured result with the paper's statement.
Every setting is a parameter of :class:`Settings`, with the full and the quick
(test) values side by side.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
import math
import os
from pathlib import Path
import tempfile
from typing import Any

import numpy as np

from ..analysis.check import check_out_dir, check_seed, run_checks
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..errors import FdivError
from ..analysis.evaluate import evaluate_class
from ..analysis.learning import landscape, train
from ..trajectory import sample_trajectories
from .experiments import dagger_counterexample, dagger_search, steering_fits
from .h1 import SWITCH_NOISES, SwitchPoints, bandit_switch_points, gridworld_reading, sweep_bandit
from .h2 import h2_experiment, h2_matrix_figure, h2_study, h2_study_quick, h2_summary
from .h3 import h3_basin_study, h3_experiment
from . import studies
from .readings import Outcome, verdict

__all__ = ["Settings", "run_experiments", "write_figures", "claims", "control_noise_switch_points", "reproduce_report",
           "FIGURE_IDS", "FULL_OUT", "QUICK_OUT", "default_out"]

#: Where the full run writes its figures and report.html, and where a quick run does: both folders are
#: ignored by git, so a fresh clone stays clean; the committed figures/ is rewritten only when ``out``
#: names it (``fdiv reproduce --out figures``), and a quick run never overwrites a full run's output.
FULL_OUT = "reproduction"
QUICK_OUT = "reproduction/quick"


def default_out(quick: bool) -> str:
    """The figure directory of a full or a quick run."""
    return QUICK_OUT if quick else FULL_OUT


#: The figures written, in order.
FIGURE_IDS = ("intro-steering", "cartoon-modes", "bandit-expert", "gridworld", "gridworld-expert",
              "gridworld-rollouts", "table1", "control-noise", "control-noise-switch-points", "h1-gridworld-readings",
              "h2-true-vs-estimated", "h2-matrix", "h3-landscape-bandit", "h3-basins", "dagger-counterexample",
              "mujoco")


@dataclass(frozen=True)
class Settings:
    """What :func:`run_experiments` runs (defaults: the full run; :meth:`quick` for tests)."""

    seed: int = 0
    check_cases: int = 200
    h2_samples: int = 1000
    h2_repeats: int = 10
    h2_policies: int = 200
    h2_estimator: str = "bounded"
    h3_seeds_bandit: int = 50
    h3_seeds_grid: int = 20
    h3_iterations: int = 300
    sweep_steps: int = 49
    rollouts: int = 30
    mujoco_runs: str = "results/mujoco/main"

    @classmethod
    def quick(cls, seed: int = 0) -> "Settings":
        """A reduced run (under a minute on two cores)."""
        return cls(seed=seed, check_cases=12, h2_samples=300, h2_repeats=3, h2_policies=30, h3_seeds_bandit=6,
                   h3_seeds_grid=4, h3_iterations=60, sweep_steps=13, rollouts=15)

    def with_runs(self, path: str | None) -> "Settings":
        """The same settings reading MuJoCo logs from ``path``."""
        from dataclasses import replace

        return self if path is None else replace(self, mujoco_runs=str(path))


#: The stages of :func:`run_experiments` and their weights in the progress fraction: about the share
#: of the full run's time each takes on two cores (measured: H2 22 s, checks 25 s, DAgger 4.5 s, H3 2.5 s,
#: the rest under a second); H2, H3 and the checks also report their own progress inside their share.
STAGES = (("steering fits", 1), ("H1 bandit", 1), ("H1 gridworld", 1), ("control noise sweep", 1),
          ("H2 estimation", 40), ("H3 landscapes", 1), ("H3 policy gradient", 5), ("appendix checks", 45),
          ("DAgger counterexample", 8), ("H1 gridworld readings", 30), ("H2 readings", 90), ("other readings", 3))


def run_experiments(settings: Settings, progress: Callable[..., None] | None = None) -> dict[str, Any]:
    """Every experiment, in order.

    ``progress(done, total, stage)`` is called as work finishes, in units of
    :data:`STAGES`' weights (a stage's own progress, where it reports one,
    moves the fraction inside its share), so the fraction follows the time.
    """
    total = 1000
    weights = dict(STAGES)
    scale = total / sum(weights.values())
    start = {name: round(scale * sum(w for n, w in STAGES[:i])) for i, (name, _) in enumerate(STAGES)}
    current = {"name": None}

    def step(name: str) -> None:
        """The previous stage is done (reported whole), ``name`` starts (reported at its start)."""
        if progress and current["name"] is not None:
            prev = current["name"]
            progress(start[prev] + round(scale * weights[prev]), total, prev)
        if progress and name:
            progress(start[name], total, name)
        current["name"] = name

    def inner(done: int, of: int, _stage: str | None = None) -> None:
        name = current["name"]
        if progress and name is not None and of:
            progress(start[name] + round(scale * weights[name] * min(done, of) / of), total, name)

    out: dict[str, Any] = {"settings": asdict(settings)}
    keys = ("rkl", "js", "kl")
    step("steering fits")
    out["steering"] = steering_fits(keys)
    b, g = bandit(), gridworld()
    out["bandit_problem"], out["grid_problem"] = b, g
    step("H1 bandit")
    out["h1_bandit"] = evaluate_class(b, divergences=keys)
    step("H1 gridworld")
    out["h1_grid"] = evaluate_class(g, divergences=keys)
    step("control noise sweep")
    out["sweep"] = sweep_bandit(np.linspace(0.01, 0.49, settings.sweep_steps), divergences=keys)
    step("H2 estimation")
    out["h2"] = h2_experiment(g, divergences=keys, samples=settings.h2_samples, repeats=settings.h2_repeats,
                              estimator=settings.h2_estimator, seed=settings.seed, max_policies=settings.h2_policies,
                              progress=inner)
    step("H3 landscapes")
    out["landscape_bandit"] = landscape(b, divergences=keys)
    out["landscape_grid"] = landscape(g, divergences=keys, points=181)
    step("H3 policy gradient")
    algos = ("rkl-vim", "js-vim", "kl-vim")
    out["h3_bandit"] = h3_experiment(b, algos=algos, seeds=settings.h3_seeds_bandit, iterations=settings.h3_iterations)
    out["h3_grid"] = h3_experiment(g, algos=algos, seeds=settings.h3_seeds_grid, iterations=settings.h3_iterations,
                                   progress=inner)
    out["h3_examples"] = {env: {a.split("-")[0]: train(pb, a, iterations=settings.h3_iterations, seed=settings.seed,
                                                        exact=True).final_policy for a in algos}
                          for env, pb in (("bandit", b), ("gridworld", g))}
    step("appendix checks")
    out["checks"] = run_checks(cases=settings.check_cases, seed=settings.seed, progress=inner)
    step("DAgger counterexample")
    out["dagger"] = dagger_counterexample()
    states, _ = sample_trajectories(g.mdp, g.expert, settings.rollouts, np.random.default_rng(settings.seed))
    out["rollouts"] = list(states)
    out["dagger_search"] = dagger_search()
    from ..mujoco.runlogs import find_runs

    root = Path(settings.mujoco_runs)
    out["mujoco_runs"] = find_runs(root) if root.is_dir() else []
    out["mujoco_root"] = root
    step("H1 gridworld readings")
    quick = settings.check_cases < Settings.check_cases  # the quick settings evaluate a declared sample
    out["readings"] = {"h1-gridworld": studies.h1_gridworld_study(quick, progress=inner)}
    step("H2 readings")
    out["h2_study"] = (h2_study_quick if quick else h2_study)(progress=inner)
    step("other readings")
    out["switch_points"] = control_noise_switch_points(settings)
    out["readings"] |= {"h1-bandit": studies.h1_bandit_study(),
                        "control-noise": studies.control_noise_study(out["switch_points"]),
                        "dagger-counterexample": studies.dagger_study(out["dagger"], out["dagger_search"]),
                        "intro-bc-crashes": studies.steering_study()}
    out["h3_basins"] = {env: h3_basin_study(env) for env in ("bandit", "gridworld")}
    step("")  # the last stage is done
    return out


def _figures(data: dict[str, Any]) -> dict[str, Any]:
    from . import figures as F

    b, g = data["bandit_problem"], data["grid_problem"]
    h1b, h1g = data["h1_bandit"], data["h1_grid"]
    keys = list(h1b.optimal)
    h1 = {"bandit": {k: b.policies.pi[h1b.optimal[k]] for k in keys},
          "gridworld": {k: g.policies.pi[h1g.optimal[k]] for k in keys}}
    h3 = {"bandit": {k: data["h3_examples"]["bandit"][k] for k in keys},
          "gridworld": {k: data["h3_examples"]["gridworld"][k] for k in keys}}
    sw = data["sweep"]
    values = {k: {name: sw.values[k][:, j] for j, name in enumerate(sw.names)} for k in keys}
    h2 = data["h2"]
    lb = data["landscape_bandit"]
    chosen = np.array([0.5, 0.5, 0.0])
    return {
        "intro-steering": F.steering_figure(data["steering"]),
        "cartoon-modes": F.cartoon_figure(data["steering"]),
        "bandit-expert": F.bandit_expert_figure(chosen, b.expert[0]),
        "gridworld": F.gridworld_figure(g.settings.to_dict()),
        "gridworld-expert": F.grid_policy_figure(g.expert, g.settings.to_dict(), title="expert policy"),
        "gridworld-rollouts": F.rollouts_figure(data["rollouts"], g.settings.to_dict()),
        "table1": F.table1_figure(h1, h3, g.settings.to_dict()),
        "control-noise": F.control_noise_figure(sw.eps, values, sw.optimal),
        "control-noise-switch-points": F.switch_points_figure(data["switch_points"]),
        "h1-gridworld-readings": F.readings_grid_figure(
            [o for o in data["readings"]["h1-gridworld"] if o.reading["centre_action"] == "up"],
            ("layout", "slip", "noise"), "horizon", title="Table 1 (b)"),
        "h2-true-vs-estimated": F.h2_figure(h2.true, {k: h2.mean(k) for k in h2.divergences}, h2.preferred),
        "h2-matrix": h2_matrix_figure(data["h2_study"]),
        "h3-landscape-bandit": F.landscape_figure(lb.theta, lb.values, lb.local_minima),
        "h3-basins": F.h3_basins_figure([data["h3_basins"]["bandit"], data["h3_basins"]["gridworld"]]),
        "dagger-counterexample": F.dagger_figure(data["dagger"]),
        **({"mujoco": F.mujoco_figure(_curves(data["mujoco_runs"]), _references(data["mujoco_runs"]))}
           if data.get("mujoco_runs") else {}),
    }


def _curves(runs: list[Path]) -> Any:
    """Mean over seeds with a 95% band, per task and divergence (:func:`~tabular_fdiv.runlogs.interval_curves`)."""
    from ..mujoco.runlogs import interval_curves

    return interval_curves(runs)


def _references(runs: list[Path]) -> Any:
    """Each task's expert and random returns, where the sweep saved them (:func:`~tabular_fdiv.runlogs.expert_references`)."""
    from ..mujoco.runlogs import expert_references

    return expert_references(runs)


def write_figures(data: dict[str, Any], out: str | Path) -> list[dict[str, Any]]:
    """Draw every figure and save it as PNG and PDF under ``out`` (each file written atomically)."""
    from .figures import save_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for fid, fig in _figures(data).items():
        paths = []
        for ext in ("png", "pdf"):
            path = out / f"{fid}.{ext}"
            fd, tmp = tempfile.mkstemp(dir=out, prefix=".tmp-", suffix=f".{ext}")
            os.close(fd)
            save_figure(fig, tmp, ext)  # the same bytes on every machine (coordinates rounded, no dates)
            os.chmod(tmp, 0o644)  # mkstemp creates 0600
            os.replace(tmp, path)
            paths.append(str(path))
        written.append({"id": fid, "paths": paths})
    return written


#: The defaults of ``fdiv estimate --max-policies`` and ``fdiv h3 --iterations``: a claim's command
#: spells out every setting of the run that differs from them.
_ESTIMATE_MAX_POLICIES = 200
_H3_ITERATIONS = 200


def _flag(name: str, value: Any, default: Any) -> str:
    """`` NAME VALUE`` where the run's value is not the command's default, else nothing."""
    return "" if value == default else f" {name} {value}"


def control_noise_switch_points(settings: Settings | dict[str, Any] | None = None) -> SwitchPoints:
    """The control-noise claim's exact switch points: rkl, js, kl under every noise model, state-action level.

    No setting changes them (``settings`` is accepted so that the claim's code reads the same as the
    others'): the quick and the full run quote the same numbers.
    """
    return bandit_switch_points("rkl,js,kl", noises=SWITCH_NOISES, level="state_action")


def _with_readings(row: dict[str, Any], outcomes: list[Outcome]) -> dict[str, Any]:
    """A claims row with its verdict computed over the readings (``readings``, ``where_holds``, ``default``)."""
    v = verdict(outcomes)
    where = v["where"]
    if len(where) == v["readings"]["total"]:
        shown = "every reading"
    elif not where:
        shown = "none"
    elif len(where) > 6:
        shown = "; ".join(where[:6]) + f"; and {len(where) - 6} more"
    else:
        shown = "; ".join(where)
    return row | {"verdict": v["verdict"], "readings": v["readings"], "where_holds": shown,
                  "default_reading": v["default"], "outcomes": v["outcomes"]}


def _one_reading(row: dict[str, Any], holds: bool | None, reading: dict[str, Any]) -> dict[str, Any]:
    """A claim measured under one reading only (its default)."""
    return _with_readings(row, [Outcome(reading, True, holds)])


def _tally(row: dict[str, Any], outcomes: list[tuple[str, bool]]) -> dict[str, Any]:
    """A claim made of many statements, each measured once: holds / partly / does not hold by count."""
    held = [k for k, ok in outcomes if ok]
    n = len(outcomes)
    v = "holds" if len(held) == n else ("partly" if held else "does not hold")
    failing = [k for k, ok in outcomes if not ok]
    return row | {"verdict": v, "readings": {"total": n, "holds": len(held), "decided": n},
                  "where_holds": "every statement" if not failing else f"all but {len(failing)}",
                  "default_reading": "as stated", "outcomes": []}


def claims(data: dict[str, Any]) -> list[dict[str, Any]]:
    """Each of the paper's claims against what was measured, its verdict computed over its readings."""
    out = []
    s = data["settings"]
    rd = data["readings"]
    h1b, h1g = data["h1_bandit"], data["h1_grid"]
    bo = {k: h1b.names[v] for k, v in h1b.optimal.items()}
    out.append(_with_readings({
        "id": "h1-bandit", "where": "Table 1 (a), section 6.1",
        "paper": "RKL's optimum collapses (A); JS and KL pick M (eps0 = 0.28)",
        "measured": f"RKL {bo['rkl']} (tied with its mirror), JS {bo['js']}, KL {bo['kl']} (uniform noise, "
                    "state-action level)", "command": "fdiv enumerate --env bandit --eps 0.28"}, rd["h1-bandit"]))
    # h1-gridworld: per reading by h1.GRIDWORLD_RULE over the measured start actions: holds iff RKL's optimum
    # starts with a side move and JS's and KL's start "up" into the centre
    gr = gridworld_reading(data["grid_problem"], h1g)
    st, cm = gr["start_actions"], gr["centre_mass"]
    through = ("JS's and KL's 'up' enters the centre" if gr["through_centre"] else
               "'up' does not enter the centre" if gr["labels_match"] else "no optimum starts into the centre")
    labels = sum(bool(o.measured["labels_match"]) for o in rd["h1-gridworld"])
    out.append(_with_readings({
        "id": "h1-gridworld", "where": "Table 1 (b), section 6.1",
        "paper": "RKL's optimum goes Right (one mode); JS and KL go Up (interpolate through the centre)",
        "measured": f"start actions RKL {st['rkl']}, JS {st['js']}, KL {st['kl']} (each tied with its mirror); "
                    f"mass on the centre {cm['rkl']:.3f} / {cm['js']:.3f} / {cm['kl']:.3f} vs the expert's "
                    f"{gr['expert_centre_mass']:.3f}: labels {'match' if gr['labels_match'] else 'differ'}, "
                    f"{through}; the labels match under {labels} of {len(rd['h1-gridworld'])} readings",
        "command": "fdiv enumerate --env gridworld --divergence rkl,js,kl"}, rd["h1-gridworld"]))
    sp = data["switch_points"]
    fm = {k: sp.first("uniform", k) for k in ("rkl", "js", "kl")}

    def _e(x: float) -> str:
        return "never" if math.isinf(x) else f"{x:.6f}"

    out.append(_with_readings({
        "id": "control-noise", "where": "Fig. (control noise), section 6.1",
        "paper": "RKL strongly prefers A (except at high control noise), KL strongly prefers M, JS between",
        "measured": f"exact switch points (uniform noise): first eps0 where M is optimal: KL {_e(fm['kl'])}, "
                    f"JS {_e(fm['js'])}, RKL {_e(fm['rkl'])}; KL picks M on {sp.share('uniform', 'kl'):.0%} of "
                    "[0, 0.5] (the rule: the order KL <= JS <= RKL and KL on M over 90% of it)",
        "command": "fdiv sweep --env bandit --exact --divergence rkl,js,kl"}, rd["control-noise"]))
    h2 = h2_summary(data["h2"])
    b = {k: h2[k]["mean_relative_bias"] for k in ("kl", "rkl", "js")}
    study = data["h2_study"]
    dflt = next(o for o in study.verdict["outcomes"] if o["default"])
    cells = "; ".join(f"{k} - rkl {v['value']:+.3f} [{v['ci'][0]:+.3f}, {v['ci'][1]:+.3f}]"
                      for k, v in dflt["measured"]["diff"].items())
    seeds = study.settings["seeds"]
    quick = s["check_cases"] < Settings.check_cases  # the quick settings ran the quick study
    out.append(_with_readings({
        "id": "h2", "where": "Fig. (true vs estimated), section 6.1",
        "paper": "sample estimates of KL and JS underestimate the divergence more than RKL's",
        "measured": f"default reading ({study.verdict['default']}): {cells or 'see the H2 table'} (95% bootstrap "
                    f"over repetitions, seeds {', '.join(map(str, seeds))}); the estimate run of the figure: "
                    f"{s['h2_estimator']} estimator, N = {s['h2_samples']}, mean relative bias KL {b['kl']:+.3f}, "
                    f"RKL {b['rkl']:+.3f}, JS {b['js']:+.3f}",
        "command": "python examples/h2_table.py" + (" --quick" if quick else "")},
        study.verdict["outcomes"]))
    for env, key, seeds in (("bandit", "h3_bandit", s["h3_seeds_bandit"]), ("gridworld", "h3_grid", s["h3_seeds_grid"])):
        r = data[key]
        study = data["h3_basins"][env]
        dflt = next(row for row in study["rows"] if row["default"])
        basin = {k: dflt["divergences"][k]["collapsed"] for k in ("rkl", "js", "kl")}
        runs = "; ".join(f"{a.split('-')[0].upper()} {r[a]['collapsed']:.0%} [{r[a]['collapsed_ci'][0]:.0%}, "
                         f"{r[a]['collapsed_ci'][1]:.0%}]" for a in ("rkl-vim", "js-vim", "kl-vim"))
        label = "" if study["slice"] is None else " (a one-dimensional slice of the family)"
        out.append(_with_readings({
            "id": f"h3-{env}", "where": f"Table 1 ({'c' if env == 'bandit' else 'd'}), section 6.1",
            "paper": "RKL-VIM's policy-gradient optimum collapses to one mode; JS-VIM's and KL-VIM's do not",
            "measured": f"exact basins of the gradient flow{label}, default reading ({study['default']}): share of "
                        f"initial angles ending collapsed RKL {basin['rkl']:.3f}, JS {basin['js']:.3f}, KL "
                        f"{basin['kl']:.3f}; {seeds} exact f-VIM runs (noisy learner), collapsed with Wilson 95%: "
                        f"{runs}",
            "command": f"python examples/h3_table.py; fdiv h3 --env {env} --seeds {seeds}"
                       + _flag("--iterations", s["h3_iterations"], _H3_ITERATIONS)},
            study["claims"]["h3-collapse"]["outcomes"]))
    lm = data["h3_basins"]["bandit"]
    dflt = next(row for row in lm["rows"] if row["default"])
    local = {k: dflt["divergences"][k]["local"] for k in ("rkl", "js", "kl")}
    out.append(_with_readings({
        "id": "h3-local-minima", "where": "hypothesis H3, section 6",
        "paper": "the landscape for KL and JS is more susceptible to local minima than RKL's",
        "measured": f"bandit, exact basins, default reading: share of initial angles ending in a minimum that is not "
                    f"global: KL {local['kl']:.3f}, JS {local['js']:.3f}, RKL {local['rkl']:.3f}",
        "command": "python examples/h3_table.py"}, lm["claims"]["h3-local-minima"]["outcomes"]))
    checks = data["checks"]
    claimed = [r for r in checks if r.claimed]
    failing = sorted({f"{r.claim.id} ({r.divergence})" for r in claimed if not r.holds})
    out.append(_tally({
        "id": "appendix", "where": "appendix A-F", "paper": "every lemma, theorem and corollary as stated",
        "measured": f"{sum(r.holds for r in claimed)} of {len(claimed)} claimed (statement, divergence) pairs "
                    f"hold on {s['check_cases']} random MDPs; failing: {', '.join(failing) or 'none'}",
        "command": f"fdiv check --cases {s['check_cases']}" + _flag("--seed", s["seed"], 0)},
        [(f"{r.claim.id} ({r.divergence})", bool(r.holds)) for r in claimed]))
    dx, ds = data["dagger"], data["dagger_search"]

    def _nums(ex: Any) -> str:
        return "; ".join(f"{label} {v['leaves']:.3f} vs {v['stays']:.3f}" for label, v in
                         (("T E[TV]", ex.dagger_tv), ("log-loss", ex.log_loss), ("trajectory TV", ex.tv),
                          ("trajectory RKL", ex.rkl)))

    found = (f"the log-loss prefers leaving while RKL prefers staying for wobble in [{ds.window[0]:.4f}, "
             f"{ds.window[1]:.4f}] (at {ds.wobble:.4f}: {_nums(ds.example)})" if ds.example is not None else
             "no wobble has the log-loss prefer leaving while RKL prefers staying")
    out.append(_with_readings({
        "id": "dagger-counterexample", "where": "appendix C, Fig. (problem with DAgger)",
        "paper": "DAgger's objective can prefer a learner that leaves the track and imitates off it; RKL penalises it",
        "measured": f"wobble {dx.params['sloppy_wobble']:g}, leaves vs stays: {_nums(dx)}; search over the wobble: "
                    f"{found}",
        "command": "python -c 'from tabular_fdiv.paper.experiments import *; print(describe(dagger_counterexample())); "
                   "print(describe(dagger_search().example))'"}, rd["dagger-counterexample"]))
    st = data["steering"]
    out.append(_with_readings({
        "id": "intro-bc-crashes", "where": "Fig. 1, section 1",
        "paper": "behaviour cloning (KL) interpolates between the modes and crashes into the obstacle",
        "measured": f"P(steer into the obstacle): KL fit {st.crash['kl']:.2f}, JS {st.crash['js']:.2f}, "
                    f"RKL {st.crash['rkl']:.2f} (learner width {st.width}; rule: KL over 0.3, RKL below KL)",
        "command": "python -c 'from tabular_fdiv.paper.experiments import *; print(steering_fits().crash)'"},
        rd["intro-bc-crashes"]))
    out.append(_mujoco_claim(data.get("mujoco_runs") or []))
    out.append(_mujoco_ablation_claim(data.get("mujoco_root")))
    return out


def _mujoco_ablation_claim(root: Path | None) -> dict[str, Any]:
    """Section 6.2's ablation row: the runs of ``<root>/../alpha0`` (alpha = 0) against ``root``'s (alpha = 0.2),
    per task and divergence (:func:`~tabular_fdiv.runlogs.alpha_ablation`); ``not run`` without them."""
    claim = {"id": "mujoco-alpha", "where": "section 6.2",
             "paper": "without the true reward (alpha = 0) the learner gets stuck at saddle points; "
                      "alpha = 0.2 converges",
             "command": "fdiv mujoco ablation --results results/mujoco/alpha0 --baseline results/mujoco/main"}
    from ..mujoco.runlogs import find_runs
    from .mujoco import alpha_ablation

    abl = None if root is None else Path(root).parent / "alpha0"
    if abl is None or not abl.is_dir() or not find_runs(abl) or not Path(root).is_dir():
        return {**claim, "measured": "not run: no logged alpha = 0 runs beside the main sweep",
                "verdict": "not run", "readings": {"total": 0, "holds": 0, "decided": 0}, "where_holds": "-",
                "default_reading": "-", "outcomes": []}
    v = alpha_ablation(abl, root)
    decided = sum(r["reading"] != "undecided" for r in v["rows"])
    return {**claim, "measured": v["measured"] + f"; budget {v['budget']:,} steps", "verdict": v["verdict"],
            "readings": {"total": len(v["rows"]), "holds": len(v["stuck_on"]), "decided": decided},
            "where_holds": ", ".join(v["stuck_on"]) or "none", "default_reading": "imitation scale as run",
            "outcomes": []}


def _mujoco_claim(runs: list[Path]) -> dict[str, Any]:
    """The MuJoCo row from the logged runs (:func:`~tabular_fdiv.runlogs.mujoco_verdict`): per task a bootstrap
    interval of the final-return difference RKL - JS over seeds, better / similar / worse against the paper's
    statement; a task with one seed is undecided (no verdict from one seed)."""
    claim = {"id": "mujoco", "where": "Fig. (MuJoCo), section 6.2",
             "paper": "RKL-VIM higher than GAIL on Ant, Hopper, HalfCheetah; similar on Humanoid, Reacher, Walker2d",
             "command": "fdiv mujoco compare --results results/mujoco/main"}
    if not runs:
        return {**claim, "measured": "not run: no logged runs found", "verdict": "not run",
                "readings": {"total": 0, "holds": 0, "decided": 0}, "where_holds": "-", "default_reading": "-",
                "outcomes": []}
    from .mujoco import mujoco_verdict

    v = mujoco_verdict(runs)
    frac = v.get("budget_fraction")
    budget = "" if frac is None else f"; budget {v['budget']:,} steps = {frac:.0%} of a 1M-step reference"
    raw_root = Path(runs[0]).parents[1].parent / "raw" if runs else None
    if raw_root is not None and raw_root.is_dir():
        from ..mujoco.runlogs import find_runs

        raw = find_runs(raw_root)
        if raw:
            budget += f"; the raw imitation scale (the paper's formula): {mujoco_verdict(raw)['measured']}"
    tasks = v.get("tasks", [])
    decided = len(tasks) - len(v.get("undecided_on", []))
    return {**claim, "measured": v["measured"] + budget, "verdict": v["verdict"],
            "readings": {"total": 6, "holds": len(v.get("holds_on", [])), "decided": decided},
            "where_holds": ", ".join(v.get("holds_on", [])) or "none", "default_reading": "imitation scale as run",
            "outcomes": []}


def _logged_runs(path: str | None) -> list[Path]:
    """The MuJoCo run directories under ``path`` (default ``results/mujoco/main``, the sweep), read and checked now.

    A directory named with ``--mujoco-runs`` must exist and hold at least one
    run; the default one may be absent (the claim is then "not run").
    Malformed logs are refused here, before a minute of experiments, and so
    are the siblings the claims read: ``../raw`` (the raw imitation scale)
    and ``../alpha0`` (the ablation, against these runs).
    """
    from ..mujoco.runlogs import find_runs, group_curves, load_config
    from .mujoco import alpha_ablation, mujoco_verdict

    root = Path(Settings.mujoco_runs if path is None else path)
    if not root.is_dir():
        if path is None:
            return []
        raise FdivError(f"mujoco_runs: {str(path)!r} is not a directory (expected logged runs, "
                        "each a folder with config.json and progress.csv)")
    runs = find_runs(root)
    if path is not None and not runs:
        raise FdivError(f"mujoco_runs: no logged runs (folders with config.json and progress.csv) under {str(path)!r}")
    try:
        group_curves(runs)
        for r in runs:
            int(load_config(r)["timesteps"])
        if runs:
            mujoco_verdict(runs, n_boot=100)
            for sib in ("raw", "alpha0"):
                d = root.parent / sib
                if d.is_dir() and find_runs(d):
                    mujoco_verdict(d, n_boot=100)
                    if sib == "alpha0":
                        alpha_ablation(d, root, n_boot=100)
    except FdivError as e:
        raise FdivError(f"mujoco_runs: {e}"[:300]) from None
    except (UnicodeDecodeError, KeyError, TypeError, ValueError, IndexError) as e:
        raise FdivError(f"mujoco_runs: malformed run log under {str(root)!r}: {type(e).__name__}: {e}"[:300]) from None
    return runs


def reproduce_report(out: str | Path | None = None, *, quick: bool = False, seed: int = 0,
                     mujoco_runs: str | None = None, figures: bool = True,
                     progress: Callable[..., None] | None = None) -> dict[str, Any]:
    """Run everything, write the figures and return the claims.

    Args:
        out: the figure directory; default :data:`FULL_OUT` (``reproduction/``) for
            the full run and :data:`QUICK_OUT` (``reproduction/quick/``) for a quick
            one, so that a quick run never overwrites the full run's figures
            (the committed ``figures/`` only when named).
            An existing file is refused.
        quick: the reduced settings (:meth:`Settings.quick`); the claims'
            commands then reproduce the quick numbers.
        seed: seed of every random experiment (an integer >= 0).
        mujoco_runs: logged MuJoCo runs (default ``results/mujoco/main``, the sweep, which may
            be absent); a directory named here must hold runs.
        figures: ``False`` computes the claims without drawing or writing anything.

    Every argument is checked before any experiment runs.

    Returns:
        ``{"figures": [{"id", "paths"}], "claims": [{"id", "where", "paper",
        "measured", "verdict", "command"}], "settings": {...}, "report_html": path}``
        (``report_html``: the self-contained page, :mod:`~tabular_fdiv.paper.report_html`,
        only where figures are written).
    """
    seed = check_seed(seed)
    if figures:
        out = check_out_dir("out", default_out(quick) if out is None else out)
    _logged_runs(mujoco_runs)
    settings = (Settings.quick(seed) if quick else Settings(seed=seed)).with_runs(mujoco_runs)
    from .report_html import StageClock, write_report_html

    clock = StageClock(progress)
    data = run_experiments(settings, clock)
    with clock.stage("figures"):
        figs = write_figures(data, out) if figures else []
    with clock.stage("claims"):
        result = {"figures": figs, "claims": claims(data), "settings": asdict(settings)}
    if figures:  # the whole run on one self-contained page beside the figures
        result["report_html"] = str(write_report_html(result, out, stages=clock.times(), quick=quick))
    return result
