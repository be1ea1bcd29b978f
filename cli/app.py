"""The ``fdiv`` typer application: parse, call one library function, render.

Bad input of any kind (a library :class:`~tabular_fdiv.errors.FdivError` or a
click usage error) ends with one line on stderr and exit status 2.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import re
import sys
from typing import Annotated, Any, Optional

from rich.console import Console
import typer
import typer.core

from . import reports
from tabular_fdiv import resources
from tabular_fdiv.errors import FdivError

from . import render

__all__ = ["app", "main"]


class OneLineErrors(typer.core.TyperGroup):
    """A command group whose errors are one line on stderr with exit status 2.

    Typer (0.29 and later) carries its own copy of click, whose exceptions all
    derive from :class:`typer.TyperException`; they and the library's
    :class:`FdivError` are caught here, whatever subcommand raised them.  A
    value click could not convert is quoted in the line (click's own message
    names only the option).
    """

    def main(self, args: Any = None, prog_name: Any = None, complete_var: Any = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        try:
            repeated = _repeated_option(self, argv)
            if repeated:
                _fail(f"{repeated}: given more than once (each option takes one value; repeatable ones say so)")
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
        except typer.TyperException as e:
            if type(e).__name__ == "NoArgsIsHelpError":  # typer has printed the help
                sys.exit(0)
            message = e.format_message() if hasattr(e, "format_message") else str(e)
            if type(e).__name__ == "BadParameter":
                given = _raw_value(argv, getattr(getattr(e, "param", None), "opts", None) or [])
                if given is not None and not re.search(rf"(?<![\w.]){re.escape(given)}(?![\w.])", message):
                    message = f"{message.rstrip('.')}, got {given!r}"
            _fail(message)
        except FdivError as e:
            _fail(str(e))
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


def _value_options(command: Any) -> tuple[set[str], set[str]]:
    """(spellings of the options that take one value, spellings of the single-use flags) of a command."""
    single, flags = set(), set()
    for p in getattr(command, "params", []):
        if type(p).__name__ != "TyperOption" and not hasattr(p, "is_flag"):
            continue
        if getattr(p, "multiple", False):
            continue
        (flags if getattr(p, "is_flag", False) else single).update(p.opts)
    return single, flags


def _repeated_option(group: Any, argv: list[str]) -> Optional[str]:
    """The first option given twice where it takes one value (click would silently keep the last)."""
    command, i = group, 0
    while hasattr(command, "commands"):  # walk down to the subcommand, skipping group-level options
        single, _ = _value_options(command)
        while i < len(argv) and argv[i].startswith("-") and argv[i] != "--":
            i += 2 if argv[i] in single else 1
        if i >= len(argv) or argv[i] not in command.commands:
            return None
        command, i = command.commands[argv[i]], i + 1
    single, flags = _value_options(command)
    seen: set[str] = set()
    names = {o: o for o in single | flags}
    for p in getattr(command, "params", []):  # one name per option, whatever the spelling
        for o in getattr(p, "opts", []):
            names[o] = p.opts[0]
    j = i
    while j < len(argv) and argv[j] != "--":
        a = argv[j].split("=", 1)[0]
        if a in single or a in flags:
            key = names[a]
            if key in seen:
                return key
            seen.add(key)
            j += 2 if a in single and "=" not in argv[j] else 1
        else:
            j += 1
    return None


def _raw_value(argv: list[str], opts: list[str]) -> Optional[str]:
    """The last value given on the command line to an option spelled as one of ``opts``."""
    found = None
    for i, a in enumerate(argv):
        if a == "--":
            break
        for o in opts:
            if a == o and i + 1 < len(argv):
                found = argv[i + 1]
            elif o.startswith("--") and a.startswith(o + "="):
                found = a[len(o) + 1:]
    return found


def _fail(message: str) -> None:
    """``error: MESSAGE`` as one line on stderr (whitespace and newlines collapsed), exit status 2."""
    line = " ".join(str(message).split()) or "invalid input"
    typer.echo("error: " + line, err=True)
    sys.exit(2)


app = typer.Typer(cls=OneLineErrors, no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False,
                  help="Exact analysis of imitation learning as f-divergence minimisation.")

def _print_version(given: bool) -> None:
    if given:
        from tabular_fdiv._version import __version__

        typer.echo(f"fdiv (tabular-fdiv) {__version__}")
        raise typer.Exit()


@app.callback()
def options(
    max_memory: Annotated[Optional[str], typer.Option(
        "--max-memory", help="Refuse computations estimated to need more memory than this (e.g. 8GiB, 500MB); "
                             "default: half the memory available.")] = None,
    version: Annotated[bool, typer.Option("--version", is_eager=True, callback=_print_version,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Exact analysis of imitation learning as f-divergence minimisation."""
    resources.set_memory_limit(None if max_memory is None else resources.parse_size(max_memory))


JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document instead of tables.")]
NpzOpt = Annotated[Optional[Path], typer.Option("--npz", help="Also write every array, exactly, to this .npz file.")]
DivOpt = Annotated[Optional[str], typer.Option(
    "--divergence", help=f"Comma-separated registry names ({', '.join(reports.DIVERGENCE_NAMES)}), "
                         "families as name=value (alpha=2); default: all.")]
LimitOpt = Annotated[Optional[int], typer.Option(
    "--trajectory-limit", help="Refuse trajectory enumeration beyond this many trajectories.")]

# The problem: --env NAME (bandit, gridworld, a gymnasium toy-text id) or --mdp FILE, and the factory's options.
# Options a factory does not take are refused by the library, naming them.
EnvOpt = Annotated[Optional[str], typer.Option(
    "--env", help="bandit, gridworld, or a gymnasium toy-text id (FrozenLake-v1, FrozenLake8x8-v1, "
                  "CliffWalking-v1, CliffWalkingSlippery-v1, Taxi-v4; extra 'gym').")]
MdpOpt = Annotated[Optional[Path], typer.Option("--mdp", help="A JSON MDP file (instead of --env).")]
EpsOpt = Annotated[Optional[float], typer.Option(
    "--eps", help="Control noise of the class (bandit: eps0; gridworld: eps1; files: overrides the file's).")]
NoiseOpt = Annotated[Optional[str], typer.Option("--noise", help="Control-noise model: uniform, uniform_other, none.")]
HorizonOpt = Annotated[Optional[int], typer.Option("--horizon", help="Horizon T (gridworld, gymnasium: required).")]
Eps2Opt = Annotated[Optional[float], typer.Option("--eps2", help="Gridworld transition noise.")]
TNoiseOpt = Annotated[Optional[str], typer.Option("--transition-noise", help="Gridworld slip model: random, perpendicular, stay.")]
StartOpt = Annotated[Optional[str], typer.Option("--start", help="Gridworld start cell 'row,col'.")]
TerminalOpt = Annotated[Optional[str], typer.Option("--terminal", help="Gridworld terminal cell 'row,col'.")]
RowsOpt = Annotated[Optional[int], typer.Option("--rows", help="Gridworld rows.")]
ColsOpt = Annotated[Optional[int], typer.Option("--cols", help="Gridworld columns.")]
ObstacleOpt = Annotated[Optional[list[str]], typer.Option("--obstacle", help="Gridworld obstacle cell 'row,col' (repeatable).")]
EnvArgOpt = Annotated[Optional[list[str]], typer.Option(
    "--env-arg", help="key=value passed to gymnasium.make (repeatable), e.g. is_slippery=false, map_name=8x8.")]
ExpertKindOpt = Annotated[Optional[str], typer.Option(
    "--expert", help="Gymnasium expert: optimal (uniform over the actions optimal under the discounted reward) or uniform.")]
GammaOpt = Annotated[Optional[float], typer.Option("--gamma", help="Gymnasium: discount of the optimal expert (default 0.99).")]


def _given(**kwargs: Any) -> dict[str, Any]:
    """Only the options the user gave: the library owns every default."""
    return {k: v for k, v in kwargs.items() if v is not None}


def _problem(env: Optional[str], mdp: Optional[Path], **options: Any) -> dict[str, Any]:
    """``env``, ``mdp`` and the factory options the user gave, as the reports take them."""
    return {"env": env, "mdp": mdp, "env_options": _given(**options)}


def _show(report: dict[str, Any], as_json: bool, draw: Callable[[dict[str, Any], Console], None]) -> None:
    if as_json:
        render.emit_json(report)
    else:
        draw(report, Console())


@app.command("enumerate")
def enumerate_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    level: Annotated[Optional[str], typer.Option("--level", help="state_action, state or trajectory.")] = None,
    divergence: DivOpt = None,
    top: Annotated[Optional[int], typer.Option("--top", help="List this many best policies per divergence for large classes.")] = None,
    trajectory_limit: LimitOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """H1: evaluate the whole policy class exactly and show each divergence's optimum."""
    with render.progress_bar("policies") as advance:
        report = reports.enumerate_report(**_problem(
            env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise,
            start=start, terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg,
            expert=expert, gamma=gamma),
            **_given(level=level, divergences=divergence, top=top, trajectory_limit=trajectory_limit), progress=advance)
    _show(report, as_json, render.render_enumerate)


@app.command("optimize")
def optimize_cmd(
    divergence: Annotated[str, typer.Option("--divergence", help="Comma-separated registry names (state_action: any; "
                                                                 "trajectory: kl, rkl).")],
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    level: Annotated[Optional[str], typer.Option("--level", help="state_action (the paper's objective, default) or trajectory.")] = None,
    klass: Annotated[Optional[str], typer.Option("--class", help="deterministic (one option per state) or stochastic (mixtures).")] = None,
    time_indexed: Annotated[bool, typer.Option("--time-indexed", help="Allow policies that depend on time.")] = False,
    max_nodes: Annotated[Optional[int], typer.Option("--max-nodes", help="Node budget of the search (then certified: false).")] = None,
    time_limit: Annotated[Optional[float], typer.Option("--time-limit", help="Seconds budget of the state-action search.")] = None,
    npz: NpzOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Certified global optima over the class without enumerating it, one per divergence."""
    with render.progress_bar("optimum") as advance:
        report = reports.optimize_report(**_problem(
            env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise,
            start=start, terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg,
            expert=expert, gamma=gamma),
            divergences=divergence, time_indexed=time_indexed,
            **_given(level=level, klass=klass, max_nodes=max_nodes, time_limit=time_limit), progress=advance, npz=npz)
    _show(report, as_json, render.render_optimize)


@app.command("estimate")
def estimate_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    divergence: Annotated[Optional[str], typer.Option("--divergence", help="Comma-separated names (default kl,rkl,js).")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", help="State-action pairs per sample (N).")] = None,
    repeats: Annotated[Optional[int], typer.Option("--repeats", help="Repetitions (R).")] = None,
    estimator: Annotated[Optional[str], typer.Option("--estimator", help="tabular, linear, bounded or fgan.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed (>= 0).")] = None,
    mode: Annotated[Optional[str], typer.Option("--mode", help="rollouts (the paper's) or iid pairs.")] = None,
    max_policies: Annotated[Optional[int], typer.Option("--max-policies", help="Subsample larger classes to this many policies.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """H2: sample estimates against the true divergence for every policy; preferred policies."""
    with render.progress_bar("estimation") as advance:
        report = reports.estimate_report(**_problem(
            env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
            terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
            **_given(divergences=divergence, samples=samples, repeats=repeats, estimator=estimator, seed=seed, mode=mode,
                     max_policies=max_policies), progress=advance)
    _show(report, as_json, render.render_estimate)


@app.command("landscape")
def landscape_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    divergence: Annotated[Optional[str], typer.Option("--divergence", help="Comma-separated names (default rkl,js,kl).")] = None,
    points: Annotated[Optional[int], typer.Option("--points", help="Grid points on [-pi, pi).")] = None,
    mapping: Annotated[Optional[str], typer.Option("--mapping", help="Bandit only: actions of V[0], V[1], V[2] (abc literal, acb).")] = None,
    level: Annotated[Optional[str], typer.Option("--level", help="state_action, or trajectory (kl, rkl, ...).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """H3: the exact divergence along the policy angle; local minima, collapsed or covering."""
    report = reports.landscape_report(**_problem(
        env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
        terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
        **_given(divergences=divergence, points=points, mapping=mapping, level=level))
    _show(report, as_json, render.render_landscape)


@app.command("train")
def train_cmd(
    algo: Annotated[str, typer.Option("--algo", help="kl-vim, rkl-vim, js-vim, rkl-ivim, dre, bc or dagger.")],
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    iterations: Annotated[Optional[int], typer.Option("--iterations", help="Iterations.")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", help="State-action pairs per iteration.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed (>= 0).")] = None,
    init: Annotated[Optional[float], typer.Option("--init", help="Initial parameter (every state); default random.")] = None,
    exact: Annotated[bool, typer.Option("--exact", help="Exact occupancies instead of samples (VIMs, i-VIM, BC).")] = False,
    mapping: Annotated[Optional[str], typer.Option("--mapping", help="Bandit only: action mapping (abc, acb).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Run one algorithm; exact divergence after every iteration."""
    with render.progress_bar("iterations") as advance:
        report = reports.train_report(**_problem(
            env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
            terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
            algo=algo, **_given(iterations=iterations, samples=samples, seed=seed, init=init, mapping=mapping,
                                exact=exact or None), progress=advance)
    _show(report, as_json, render.render_train)


@app.command("h3")
def h3_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    algos: Annotated[Optional[str], typer.Option("--algos", help="Comma-separated algorithms (default rkl-vim,js-vim,kl-vim).")] = None,
    seeds: Annotated[Optional[int], typer.Option("--seeds", help="Runs per algorithm.")] = None,
    iterations: Annotated[Optional[int], typer.Option("--iterations", help="Iterations per run.")] = None,
    sampled: Annotated[bool, typer.Option("--sampled", help="Sampled updates instead of exact occupancies.")] = False,
    mapping: Annotated[Optional[str], typer.Option("--mapping", help="Bandit only: action mapping (abc, acb).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """H3: over many seeds and initial angles, the share of runs that collapse onto one mode."""
    with render.progress_bar("runs") as advance:
        report = reports.h3_report(**_problem(
            env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
            terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
            exact=not sampled, **_given(algos=algos, seeds=seeds, iterations=iterations, mapping=mapping), progress=advance)
    _show(report, as_json, render.render_h3)


@app.command("reproduce")
def reproduce_cmd(
    out: Annotated[Optional[Path], typer.Option("--out", help="Directory for the figures and report.html (default "
                                                              "reproduction/, reproduction/quick/ with --quick; "
                                                              "--out figures rewrites the committed figures).")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="A reduced run (fewer seeds and samples), under a minute; its "
                                                         "figures go to reproduction/quick/ (never over the full run's) and "
                                                         "its claims list commands for the quick numbers.")] = False,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of every random experiment (>= 0).")] = None,
    mujoco_runs: Annotated[Optional[str], typer.Option("--mujoco-runs", help="A directory of logged MuJoCo runs "
                                                                              "(default results/mujoco/main, the sweep); "
                                                                              "its siblings raw/ and alpha0/, where "
                                                                              "present, give the raw-scale reading and "
                                                                              "the alpha = 0 ablation.")] = None,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the claims as a markdown table.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Every table and figure of the paper, and a claim-by-claim report.

    The full run writes reproduction/, --quick reproduction/quick/ (both ignored by git) unless --out says
    otherwise; --out figures rewrites the committed figures.
    """
    from tabular_fdiv.paper import reproduce

    with render.progress_bar("reproducing") as advance:
        report = reproduce.reproduce_report(**_given(out=out, seed=seed, mujoco_runs=mujoco_runs), quick=quick,
                                            progress=advance)
    if markdown:
        print(render.claims_markdown(report))
    else:
        _show(report, as_json, render.render_reproduce)


@app.command("sweep")
def sweep_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    eps_from: Annotated[Optional[float], typer.Option("--eps-from", help="First control noise.")] = None,
    eps_to: Annotated[Optional[float], typer.Option("--eps-to", help="Last control noise.")] = None,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Number of values.")] = None,
    level: Annotated[Optional[str], typer.Option("--level", help="state_action, state or trajectory.")] = None,
    divergence: DivOpt = None,
    exact: Annotated[bool, typer.Option("--exact", help="Bandit only: the exact switch points of the optimum over "
                                                        "eps0 in [0, 0.5] by root finding, for the --noise given or "
                                                        "every noise model (no grid).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Each divergence's optimum (and, for small classes, every policy's value) against the control noise."""
    with render.progress_bar("control noise") as advance:
        report = reports.sweep_report(**_problem(
            env, mdp, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
            terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
            **_given(eps_from=eps_from, eps_to=eps_to, steps=steps, level=level, divergences=divergence),
            exact=exact, progress=advance)
    _show(report, as_json, render.render_sweep)


@app.command("occupancy")
def occupancy_cmd(
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
    policy: Annotated[str, typer.Option("--policy", help="Policy name: expert, uniform, a file's, or one of the class.")] = "expert",
    per_time: Annotated[bool, typer.Option("--per-time", help="Print the per-time table however large it is.")] = False,
    npz: NpzOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Exact per-time state, average state and state-action distributions of a policy."""
    report = reports.occupancy_report(**_problem(
        env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
        terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma),
        policy=policy, per_time=per_time, npz=npz)
    _show(report, as_json, render.render_occupancy)


@app.command("divergence")
def divergence_cmd(
    learner: Annotated[str, typer.Option("--learner", help="Learner policy name (q): uniform, a file's, or one of the class.")],
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    gamma: GammaOpt = None,
    expert: Annotated[str, typer.Option("--expert", help="Expert policy name (p); default: the problem's expert.")] = "expert",
    divergence: DivOpt = None,
    trajectory_limit: LimitOpt = None,
    mc_samples: Annotated[Optional[int], typer.Option("--mc-samples", help="Trajectories for Monte Carlo estimates beyond the limit.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the Monte Carlo estimates (>= 0).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Every divergence D_f(expert, learner) at the trajectory, state-action and state level."""
    report = reports.divergence_report(**_problem(
        env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
        terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, gamma=gamma),
        expert=expert, learner=learner, **_given(divergences=divergence, trajectory_limit=trajectory_limit,
                                                 mc_samples=mc_samples, seed=seed))
    _show(report, as_json, render.render_divergence)


@app.command("export")
def export_cmd(
    out: Annotated[Path, typer.Option("--out", help="The JSON file to write (must not exist).")],
    env: EnvOpt = None, mdp: MdpOpt = None, eps: EpsOpt = None, noise: NoiseOpt = None, horizon: HorizonOpt = None,
    eps2: Eps2Opt = None, transition_noise: TNoiseOpt = None, start: StartOpt = None, terminal: TerminalOpt = None,
    rows: RowsOpt = None, cols: ColsOpt = None, obstacle: ObstacleOpt = None, env_arg: EnvArgOpt = None,
    expert: ExpertKindOpt = None, gamma: GammaOpt = None,
) -> None:
    """Write the problem as a JSON MDP file that every --mdp command reads back to the same output."""
    doc = reports.export_report(**_problem(
        env, mdp, eps=eps, noise=noise, horizon=horizon, eps2=eps2, transition_noise=transition_noise, start=start,
        terminal=terminal, rows=rows, cols=cols, obstacles=obstacle, env_args=env_arg, expert=expert, gamma=gamma))
    render.write_json_file(doc, out)


@app.command("check")
def check_cmd(
    claim: Annotated[Optional[list[str]], typer.Option("--claim", help="Claim id (repeatable); default: all.")] = None,
    cases: Annotated[Optional[int], typer.Option("--cases", help="Number of random MDPs (default 200).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the random MDPs (>= 0).")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="Directory for counterexample files (default counterexamples/; "
                                                              "not an existing file).")] = None,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the README's summary table.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Check every theorem, lemma and corollary numerically; write counterexamples."""
    from tabular_fdiv.analysis import check

    with render.progress_bar("checking claims") as advance:
        report = check.check_report(claim, progress=advance, **_given(cases=cases, seed=seed, out=out))
    if markdown:
        print(check.check_markdown(report))
    else:
        _show(report, as_json, render.render_check)


from .mujoco import mujoco_app  # noqa: E402

app.add_typer(mujoco_app, name="mujoco")


def main() -> None:
    """Console-script entry point."""
    app()
