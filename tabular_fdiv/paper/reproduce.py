"""``fdiv reproduce``: every experiment behind the paper's tables and figures, and a claims report.

:func:`run_experiments` computes everything (nothing is computed inside the
plots); :func:`write_figures` draws and saves each figure as PNG and PDF;
:func:`claims` compares each measured result with the paper's statement.
Every setting is a parameter of :class:`Settings`, with the full and the quick
(test) values side by side.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.check import check_seed, run_checks
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..errors import FdivError
from ..analysis.evaluate import evaluate_class
from ..analysis.learning import landscape, train
from ..trajectory import sample_trajectories
from .experiments import dagger_counterexample, dagger_search, steering_fits
from .h1 import SWITCH_NOISES, SwitchPoints, bandit_switch_points, sweep_bandit
from .mujoco import committed_results
from .h2 import h2_experiment, h2_matrix_figure, h2_study, h2_study_quick
from .h3 import h3_basin_study, h3_experiment
from . import studies
from .claims import StudyContext, claim_rows, run_studies

__all__ = ["Settings", "run_experiments", "write_figures", "claims", "control_noise_switch_points", "reproduce_report",
           "FIGURE_IDS", "FULL_OUT", "QUICK_OUT", "default_out", "STAGES"]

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


def _sized(full: Any, quick: Any) -> Any:
    """A setting's full-run default with its quick-run value beside it (read by :meth:`Settings.quick`)."""
    return field(default=full, metadata={"quick": quick})


@dataclass(frozen=True)
class Settings:
    """What :func:`run_experiments` runs (defaults: the full run; :meth:`quick` for tests, from each sized
    setting's quick value)."""

    seed: int = 0
    check_cases: int = _sized(200, quick=12)
    h2_samples: int = _sized(1000, quick=300)
    h2_repeats: int = _sized(10, quick=3)
    h2_policies: int = _sized(200, quick=30)
    h2_estimator: str = "bounded"
    h3_seeds_bandit: int = _sized(50, quick=6)
    h3_seeds_grid: int = _sized(20, quick=4)
    h3_iterations: int = _sized(300, quick=60)
    sweep_steps: int = _sized(49, quick=13)
    rollouts: int = _sized(30, quick=15)
    mujoco_runs: str = str(committed_results() / "main")  # relative to the package: a wheel ships the logs

    @classmethod
    def quick(cls, seed: int = 0) -> "Settings":
        """A reduced run: fewer seeds, samples and cases (each stage's measured time is in report.html)."""
        return cls(seed=seed, **{f.name: f.metadata["quick"] for f in fields(cls) if "quick" in f.metadata})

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
    current: dict[str, str | None] = {"name": None}

    def step(name: str) -> None:
        """The previous stage is done (its claims' studies run, then reported whole), ``name`` starts."""
        if current["name"] is not None:
            run_studies(current["name"], StudyContext(out, quick, inner), out["outcomes"])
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

    out: dict[str, Any] = {"settings": asdict(settings), "outcomes": {}}
    out["readings"] = out["outcomes"]  # the figures read the claims' outcomes by id
    quick = settings.check_cases < Settings.check_cases  # the quick settings evaluate declared samples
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
    out["sweep"] = sweep_bandit(np.linspace(0.01, 0.49, settings.sweep_steps).tolist(), divergences=keys)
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
    step("H1 gridworld readings")  # its claim's study (h1-gridworld) runs at the stage's end
    step("H2 readings")
    out["h2_study"] = (h2_study_quick if quick else h2_study)(progress=inner)
    step("other readings")
    out["switch_points"] = control_noise_switch_points(settings)
    out["cartoon_fits"] = studies.cartoon_fits()
    out["h3_basins"] = {env: h3_basin_study(env) for env in ("bandit", "gridworld")}
    step("")  # the last stage is done (the claims' studies of "other readings" run here)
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
    """Each task's expert and random returns, where the sweep saved them
    (:func:`~tabular_fdiv.mujoco.runlogs.expert_references`)."""
    from ..mujoco.runlogs import expert_references

    return expert_references(runs)


def write_figures(data: dict[str, Any], out: Any, *, force: bool = False) -> list[dict[str, Any]]:
    """Draw every figure and save it as PNG and PDF under ``out`` through the one writer
    (:mod:`tabular_fdiv.outputs`: each file atomic, an existing one replaced only with ``force``); ``out`` a
    folder or a checked :class:`~tabular_fdiv.outputs.DirDestination`."""
    from .. import outputs
    from .figures import save_figure

    dest = out if isinstance(out, outputs.DirDestination) else outputs.output_dir(out, "out", force=force)
    written = []
    for fid, fig in _figures(data).items():
        paths = []
        for ext in ("png", "pdf"):
            target = dest.file(f"{fid}.{ext}")
            with target.staged(f".{ext}") as tmp:
                save_figure(fig, str(tmp), ext)  # the same bytes on every machine (coordinates rounded, no dates)
            paths.append(str(target.path))
        written.append({"id": fid, "paths": paths})
    return written


def control_noise_switch_points(settings: Settings | dict[str, Any] | None = None) -> SwitchPoints:
    """The control-noise claim's exact switch points: rkl, js, kl under every noise model, state-action level.

    No setting changes them (``settings`` is accepted so that the claim's code reads the same as the
    others'): the quick and the full run quote the same numbers.
    """
    return bandit_switch_points("rkl,js,kl", noises=SWITCH_NOISES, level="state_action")


def claims(data: dict[str, Any]) -> list[dict[str, Any]]:
    """Each of the paper's claims against what was measured: one row per registered
    :class:`~tabular_fdiv.paper.claims.PaperClaim`, its verdict computed over its readings."""
    ctx = StudyContext(data, quick=_is_quick(data["settings"]))
    return claim_rows(ctx, data.get("outcomes", {}))


def _mujoco_ablation_claim(root: Path | None) -> dict[str, Any]:
    """The ``mujoco-alpha`` row alone, from ``<root>/../alpha0`` against ``root`` (its record in
    :mod:`~tabular_fdiv.paper.rows`; kept under this name for its callers)."""
    from .claims import claim_row, get_claim

    return claim_row(get_claim("mujoco-alpha"), StudyContext({"mujoco_root": root, "settings": {}}), {})


def _is_quick(settings: dict[str, Any]) -> bool:
    """Whether the settings are the quick ones (the quick run evaluates declared samples of large spaces)."""
    return settings["check_cases"] < Settings.check_cases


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
        group_curves([*runs])  # a list[str | Path] (a list parameter is invariant)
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
                     progress: Callable[..., None] | None = None, force: bool = False) -> dict[str, Any]:
    """Run everything, write the figures and return the claims.

    Args:
        out: the figure directory; default :data:`FULL_OUT` (``reproduction/``) for
            the full run and :data:`QUICK_OUT` (``reproduction/quick/``) for a quick
            one, so that a quick run never overwrites the full run's figures
            (the committed ``figures/`` only when named).
            An existing file is refused, and so are figure files (or report.html) already
            there unless ``force``: checked, with a real temporary file, before any work.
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
    dest: Any = out  # the checked DirDestination where figures are written
    if figures:
        from .. import outputs

        names = [f"{fid}.{ext}" for fid in FIGURE_IDS for ext in ("png", "pdf")] + ["report.html"]
        dest = outputs.output_dir(default_out(quick) if out is None else out, "out", force=force, files=names)
    _logged_runs(mujoco_runs)
    settings = (Settings.quick(seed) if quick else Settings(seed=seed)).with_runs(mujoco_runs)
    from .report_html import StageClock, write_report_html

    clock = StageClock(progress)
    data = run_experiments(settings, clock)
    with clock.stage("figures"):
        figs = write_figures(data, dest) if figures else []
    with clock.stage("claims"):
        result = {"figures": figs, "claims": claims(data), "settings": asdict(settings)}
    if figures:  # the whole run on one self-contained page beside the figures
        result["report_html"] = str(write_report_html(result, dest, stages=clock.times(), quick=quick))
    return result
