"""The ``fdiv`` typer application: parse, call one library function, render.

Bad input of any kind (a library :class:`~tabular_fdiv.errors.FdivError` or a
click usage error) ends with one line on stderr and exit status 2.

Start-up: importing this module imports typer and the library's error type,
nothing of numpy, scipy or the analyses (the input and output layers load when
an option or a command needs them).  The commands that take
a problem are :class:`LazyCommand` records until a command line names one (its
options are read from the factories' settings records then), so ``fdiv --help``
lists them without building them; each command imports its report function
(:mod:`.reports`) and renderer (:mod:`.render`) when it runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import enum
import inspect
import re
import sys
from typing import Annotated, Any, Optional

import typer
import typer.core

from tabular_fdiv.errors import FdivError

__all__ = ["app", "main", "build_app", "problem_factories", "problem_options", "PROBLEM_COMMANDS", "LazyCommand"]


class OneLineErrors(typer.core.TyperGroup):
    """A command group whose errors are one line on stderr with exit status 2.

    Typer (0.29 and later) carries its own copy of click, whose exceptions all
    derive from :class:`typer.TyperException`; they and the library's
    :class:`FdivError` are caught here, whatever subcommand raised them.  A
    value click could not convert is quoted in the line (click's own message
    names only the option).
    """

    def main(self, args: Any = None, prog_name: Any = None, complete_var: Any = None,  # type: ignore[override]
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
            m = re.match(r"Invalid value for '([^']+)': (?:Value error, )?(.*)", message, re.S)
            if m:  # click's form to the house form: "--top: 'x' is not a valid integer"
                message = f"{m.group(1).split(' / ')[0]}: {m.group(2)}"
            if type(e).__name__ == "BadParameter":
                given = _raw_value(argv, getattr(getattr(e, "param", None), "opts", None) or [])
                if given is not None and not re.search(rf"(?<![\w.]){re.escape(given)}(?![\w.])", message):
                    message = f"{message.rstrip('.')} (got {given!r})"
            _fail(message)
        except FdivError as e:
            _fail(str(e))
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


def _value_options(command: Any) -> tuple[set[str], set[str], dict[str, str]]:
    """(spellings of the options that take one value, of the single-use flags, spelling -> first spelling)."""
    single: set[str] = set()
    flags: set[str] = set()
    names: dict[str, str] = {}
    for p in getattr(command, "params", []):
        if getattr(p, "param_type_name", "") != "option" or getattr(p, "multiple", False):
            continue
        spellings = list(p.opts) + list(getattr(p, "secondary_opts", []))
        (flags if getattr(p, "is_flag", False) else single).update(spellings)
        names.update({o: p.opts[0] for o in spellings})
    return single, flags, names


def _repeated_option(group: Any, argv: list[str]) -> Optional[str]:
    """The first option given twice where it takes one value (click would silently keep the last), at every
    level: the group's own options (``--max-memory``) as well as the subcommand's."""
    command, i = group, 0
    while True:
        single, flags, names = _value_options(command)
        seen: set[str] = set()
        while i < len(argv) and argv[i] != "--":
            a = argv[i].split("=", 1)[0]
            if hasattr(command, "commands") and not argv[i].startswith("-"):
                break
            if a in names:
                if names[a] in seen:
                    return names[a]
                seen.add(names[a])
                i += 2 if a in single and "=" not in argv[i] else 1
            else:
                i += 1
        if not hasattr(command, "commands") or i >= len(argv) or argv[i] not in command.commands:
            return None
        command, i = command.commands[argv[i]], i + 1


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


# ------------------------------------------------------------------ the problem options, declared once
def problem_factories() -> list[type[Any]]:
    """Every problem factory's settings record (the registry's named ones, gymnasium's, the file's), read now."""
    from tabular_fdiv.problems import registry
    from tabular_fdiv.problems.record import Settings

    out: list[type[Settings]] = []
    for f in registry.factories():
        cls = getattr(f, "settings", f)
        if isinstance(cls, type) and issubclass(cls, Settings) and cls not in out:
            out.append(cls)
    return out


@dataclass(frozen=True)
class ProblemOption:
    """One command-line option for a settings field, merged over the factories that declare it."""

    name: str
    flag: str
    type: type
    help: str
    choices: tuple[str, ...] | None
    multiple: bool
    kinds: tuple[str, ...]

    def annotation(self) -> Any:
        """``Annotated[Optional[...], typer.Option(...)]``: choices as a case-insensitive Enum."""
        t: Any = self.type
        if self.choices is not None:
            name = "".join(w.title() for w in self.name.split("_"))
            t = enum.Enum(name, {c: c for c in self.choices}, type=str)  # type: ignore[misc,no-redef]
        if self.multiple:
            t = list[t]
        text = f"{self.help} [{', '.join(self.kinds)}]"
        return Annotated[Optional[t], typer.Option(self.flag, help=text, case_sensitive=False, show_default=False)]


def problem_options() -> list[ProblemOption]:
    """The union of the factories' declared options (first declaration's type, help and choices)."""
    merged: dict[str, dict[str, Any]] = {}
    for cls in problem_factories():
        for o in cls.cli_options():
            m = merged.setdefault(o.name, {"spec": o, "kinds": []})
            m["kinds"].append(cls.kind)
            if (m["spec"].flag, m["spec"].type, m["spec"].multiple) != (o.flag, o.type, o.multiple):
                raise TypeError(f"problem option {o.name}: {cls.__name__} declares it differently "
                                f"({o.flag}, {o.type.__name__}) from another factory")
    return [ProblemOption(k, m["spec"].flag, m["spec"].type, m["spec"].help, m["spec"].choice_names(),
                          m["spec"].multiple, tuple(m["kinds"])) for k, m in merged.items()]


def _env_help() -> str:
    from tabular_fdiv.problems import registry
    from tabular_fdiv.problems.toytext import TOYTEXT_IDS

    names = [f.name for f in registry.ENVIRONMENTS.values()]
    return f"{', '.join(names)}, or a gymnasium toy-text id ({', '.join(TOYTEXT_IDS)}; extra 'gym')."


def _plain(v: Any) -> Any:
    """Enum members as their values; an empty repeatable option as not given."""
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v] or None
    return v


def problem_command(fn: Callable[..., Any], without: Sequence[str] = ()) -> Callable[..., Any]:
    """``fn(problem=..., **own)`` as a typer command taking ``--env``, ``--mdp`` and every problem option.

    ``problem`` is ``{"env", "mdp", "env_options"}`` (only the options given: the library owns every
    default), which the report functions take as keywords.
    """
    sig = inspect.signature(fn, eval_str=True)
    own = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in sig.parameters.values() if p.name != "problem"]
    opts = [o for o in problem_options() if o.name not in without]
    kw = inspect.Parameter.KEYWORD_ONLY
    extra = [inspect.Parameter("env", kw, default=None, annotation=Annotated[Optional[str], typer.Option(
                 "--env", help=_env_help())]),
             inspect.Parameter("mdp", kw, default=None, annotation=Annotated[Optional[str], typer.Option(
                 "--mdp", metavar="FILE", help="A JSON MDP file (instead of --env).")])]
    extra += [inspect.Parameter(o.name, kw, default=None, annotation=o.annotation()) for o in opts]
    clash = {p.name for p in own} & {p.name for p in extra}
    if clash:
        raise TypeError(f"{fn.__name__}: options {sorted(clash)} clash with problem options")

    def command(**kwargs: Any) -> Any:
        env, mdp = kwargs.pop("env"), kwargs.pop("mdp")
        if mdp is not None:  # a FIFO, a folder, a missing file: refused before the library loads
            from tabular_fdiv import inputs

            inputs.input_file("mdp", mdp)
        given = {o.name: _plain(kwargs.pop(o.name)) for o in opts}
        problem = {"env": env, "mdp": mdp, "env_options": {k: v for k, v in given.items() if v is not None}}
        return fn(problem=problem, **kwargs)

    params = own + extra
    command.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    command.__annotations__ = {p.name: p.annotation for p in params}
    command.__name__, command.__doc__, command.__module__ = fn.__name__, fn.__doc__, fn.__module__
    return command


def _given(**kwargs: Any) -> dict[str, Any]:
    """Only the options the user gave: the library owns every default."""
    return {k: v for k, v in kwargs.items() if v is not None}


def _show(report: dict[str, Any], as_json: bool, draw: Callable[[dict[str, Any], Any], None]) -> None:
    from rich.console import Console

    from . import render

    if as_json:
        render.emit_json(report)
    else:
        draw(report, Console())


def _run(report: str, draw: str, as_json: bool, label: str | None, /, **kwargs: Any) -> None:
    """``reports.<report>(**kwargs)`` (under a progress bar named ``label``, if any), shown by ``render.<draw>``.

    The report and render modules (and through them the library) are imported here, when a command runs.
    """
    from . import render, reports

    if label is None:
        result = getattr(reports, report)(**kwargs)
    else:
        with render.progress_bar(label) as advance:
            result = getattr(reports, report)(**kwargs, progress=advance)
    _show(result, as_json, getattr(render, draw))


JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document instead of tables.")]
NpzOpt = Annotated[Optional[str], typer.Option("--npz", help="Also write every array, exactly, to this new .npz "
                                                              "file (an existing one: --force).")]
ForceOpt = Annotated[bool, typer.Option("--force", help="Replace existing output files instead of refusing.")]


#: The divergence registry's rows as the ``--divergence`` help names them: a declaration, so that a command's
#: ``--help`` loads no numpy (the registry's rows are numpy functions); tests/test_help_imports.py holds it equal
#: to ``tabular_fdiv.divergences.NAMES``.
DIVERGENCE_NAMES = ("kl", "rkl", "js", "tv", "hellinger", "pearson", "neyman", "jeffreys", "gan", "js_weighted",
                    "alpha")

#: ``--divergence`` of the commands that take every registry row by default (its help names the rows).
DivOpt = Annotated[Optional[str], typer.Option(
    "--divergence", help=f"Comma-separated registry names ({', '.join(DIVERGENCE_NAMES)}), "
                         "families as name=value (alpha=2); default: all.")]

LimitOpt = Annotated[Optional[int], typer.Option(
    "--trajectory-limit", help="Refuse trajectory enumeration beyond this many trajectories.")]


# ------------------------------------------------------------------ the commands that take a problem
def enumerate_cmd(
    problem: dict[str, Any],
    level: Annotated[Optional[str], typer.Option("--level", help="state_action, state or trajectory.")] = None,
    divergence: DivOpt = None,
    top: Annotated[Optional[int], typer.Option("--top", help="List this many best policies per divergence for "
                                                             "large classes (at most the class size).")] = None,
    trajectory_limit: LimitOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """H1: evaluate the whole policy class exactly and show each divergence's optimum."""
    _run("enumerate_report", "render_enumerate", as_json, "policies", **problem, **_given(
        level=level, divergences=divergence, top=top, trajectory_limit=trajectory_limit))


def optimize_cmd(
    problem: dict[str, Any],
    divergence: Annotated[str, typer.Option("--divergence", help="Comma-separated registry names (state_action: any; "
                                                                 "trajectory: kl, rkl).")],
    level: Annotated[Optional[str], typer.Option("--level", help="state_action (the paper's objective, default) "
                                                                 "or trajectory.")] = None,
    klass: Annotated[Optional[str], typer.Option("--class", help="deterministic (one option per state) or "
                                                                 "stochastic (mixtures).")] = None,
    time_indexed: Annotated[bool, typer.Option("--time-indexed", help="Allow policies that depend on time.")] = False,
    max_nodes: Annotated[Optional[int], typer.Option("--max-nodes", help="Node budget of the search (then "
                                                                         "certified: false).")] = None,
    time_limit: Annotated[Optional[float], typer.Option("--time-limit", help="Seconds budget of the whole state-action "
                                                                             "search, every divergence together (the "
                                                                             "time left is each solver call's limit; "
                                                                             "then the best policy so far and the "
                                                                             "proven bound, certified: "
                                                                             "false).")] = None,
    npz: NpzOpt = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Certified global optima over the class without enumerating it, one per divergence."""
    _run("optimize_report", "render_optimize", as_json, "optimum", **problem, divergences=divergence,
         time_indexed=time_indexed, **_given(level=level, klass=klass, max_nodes=max_nodes, time_limit=time_limit),
         npz=npz, force=force)


def estimate_cmd(
    problem: dict[str, Any],
    divergence: Annotated[Optional[str], typer.Option("--divergence", help="Comma-separated names (default "
                                                                           "kl,rkl,js).")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", help="State-action pairs per sample (N).")] = None,
    repeats: Annotated[Optional[int], typer.Option("--repeats", help="Repetitions (R).")] = None,
    estimator: Annotated[Optional[str], typer.Option("--estimator", help="tabular, linear, bounded or fgan.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed (>= 0).")] = None,
    mode: Annotated[Optional[str], typer.Option("--mode", help="rollouts (the paper's) or iid pairs.")] = None,
    max_policies: Annotated[Optional[int], typer.Option("--max-policies", help="Subsample larger classes to this "
                                                                               "many policies.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """H2: sample estimates against the true divergence for every policy; preferred policies."""
    _run("estimate_report", "render_estimate", as_json, "estimation", **problem, **_given(
        divergences=divergence, samples=samples, repeats=repeats, estimator=estimator, seed=seed, mode=mode,
        max_policies=max_policies))


MappingOpt = Annotated[Optional[str], typer.Option("--mapping", help="Bandit only: actions of V[0], V[1], V[2] "
                                                                     "(abc literal, acb).")]


def landscape_cmd(
    problem: dict[str, Any],
    divergence: Annotated[Optional[str], typer.Option("--divergence", help="Comma-separated names (default "
                                                                           "rkl,js,kl).")] = None,
    points: Annotated[Optional[int], typer.Option("--points", help="Grid points on [-pi, pi).")] = None,
    mapping: MappingOpt = None,
    level: Annotated[Optional[str], typer.Option("--level", help="state_action, or trajectory (kl, rkl, ...).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """H3: the exact divergence along the policy angle; local minima, collapsed or covering."""
    _run("landscape_report", "render_landscape", as_json, None, **problem, **_given(
        divergences=divergence, points=points, mapping=mapping, level=level))


def train_cmd(
    problem: dict[str, Any],
    algo: Annotated[str, typer.Option("--algo", help="kl-vim, rkl-vim, js-vim, rkl-ivim, dre, bc or dagger.")],
    iterations: Annotated[Optional[int], typer.Option("--iterations", help="Iterations.")] = None,
    samples: Annotated[Optional[int], typer.Option("--samples", help="State-action pairs per iteration.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed (>= 0).")] = None,
    init: Annotated[Optional[float], typer.Option("--init", help="Initial parameter (every state); default "
                                                                 "random.")] = None,
    exact: Annotated[bool, typer.Option("--exact", help="Exact occupancies instead of samples (VIMs, i-VIM, "
                                                        "BC).")] = False,
    mapping: MappingOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Run one algorithm; exact divergence after every iteration."""
    _run("train_report", "render_train", as_json, "iterations", **problem, algo=algo, **_given(
        iterations=iterations, samples=samples, seed=seed, init=init, mapping=mapping, exact=exact or None))


def h3_cmd(
    problem: dict[str, Any],
    algos: Annotated[Optional[str], typer.Option("--algos", help="Comma-separated algorithms (default "
                                                                 "rkl-vim,js-vim,kl-vim).")] = None,
    seeds: Annotated[Optional[int], typer.Option("--seeds", help="Runs per algorithm.")] = None,
    iterations: Annotated[Optional[int], typer.Option("--iterations", help="Iterations per run.")] = None,
    sampled: Annotated[bool, typer.Option("--sampled", help="Sampled updates instead of exact occupancies.")] = False,
    mapping: MappingOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """H3: over many seeds and initial angles, the share of runs that collapse onto one mode."""
    _run("h3_report", "render_h3", as_json, "runs", **problem, exact=not sampled, **_given(
        algos=algos, seeds=seeds, iterations=iterations, mapping=mapping))


def sweep_cmd(
    problem: dict[str, Any],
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
    _run("sweep_report", "render_sweep", as_json, "control noise", **problem, **_given(
        eps_from=eps_from, eps_to=eps_to, steps=steps, level=level, divergences=divergence), exact=exact)


def occupancy_cmd(
    problem: dict[str, Any],
    policy: Annotated[str, typer.Option("--policy", help="Policy name: expert, uniform, a file's, or one of the "
                                                         "class.")] = "expert",
    per_time: Annotated[bool, typer.Option("--per-time", help="Print the per-time table however large it is.")] = False,
    npz: NpzOpt = None,
    force: ForceOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Exact per-time state, average state and state-action distributions of a policy."""
    _run("occupancy_report", "render_occupancy", as_json, None, **problem, policy=policy, per_time=per_time,
         npz=npz, force=force)


def divergence_cmd(
    problem: dict[str, Any],
    learner: Annotated[str, typer.Option("--learner", help="Learner policy name (q): uniform, a file's, or one of "
                                                           "the class.")],
    expert_policy: Annotated[str, typer.Option("--expert-policy", help="Expert policy name (p): a named policy "
                                                                       "or one of the class; default: the "
                                                                       "problem's expert (its kind: "
                                                                       "--expert).")] = "expert",
    divergence: DivOpt = None,
    trajectory_limit: LimitOpt = None,
    mc_samples: Annotated[Optional[int], typer.Option("--mc-samples", help="Trajectories for Monte Carlo estimates "
                                                                           "beyond the limit.")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the Monte Carlo estimates (>= 0).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Every divergence D_f(expert, learner) at the trajectory, state-action and state level."""
    _run("divergence_report", "render_divergence", as_json, None, **problem, expert=expert_policy, learner=learner,
         **_given(divergences=divergence, trajectory_limit=trajectory_limit, mc_samples=mc_samples, seed=seed))


def export_cmd(
    problem: dict[str, Any],
    out: Annotated[str, typer.Option("--out", help="The JSON file to write (a new one; an existing one: "
                                                    "--force).")],
    force: ForceOpt = False,
) -> None:
    """Write the problem as a JSON MDP file that every --mdp command reads back to the same output."""
    from tabular_fdiv import outputs

    from . import render, reports

    dest = outputs.output_file(out, "out", force=force)  # checked before the problem is built
    render.write_json_file(reports.export_report(**problem), dest)


#: The commands that take a problem: (name, function, problem options they do not take).
PROBLEM_COMMANDS: tuple[tuple[str, Callable[..., Any], tuple[str, ...]], ...] = (
    ("enumerate", enumerate_cmd, ()),
    ("optimize", optimize_cmd, ()),
    ("estimate", estimate_cmd, ()),
    ("landscape", landscape_cmd, ()),
    ("train", train_cmd, ()),
    ("h3", h3_cmd, ()),
    ("sweep", sweep_cmd, ("eps",)),  # the sweep's own --eps-from / --eps-to
    ("occupancy", occupancy_cmd, ()),
    ("divergence", divergence_cmd, ()),
    ("export", export_cmd, ()),
)


# ------------------------------------------------------------------ the others
def reproduce_cmd(
    out: Annotated[Optional[str], typer.Option("--out", help="Directory for the figures and report.html (default "
                                                              "reproduction/, reproduction/quick/ with --quick; "
                                                              "--out figures rewrites the committed figures).")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="A reduced run (fewer seeds and samples; each stage's "
                                                         "time is in report.html); its "
                                                         "figures go to reproduction/quick/ (never over the full "
                                                         "run's) and its claims list commands for the quick "
                                                         "numbers.")] = False,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of every random experiment (>= 0).")] = None,
    mujoco_runs: Annotated[Optional[str], typer.Option("--mujoco-runs", help="A directory of logged MuJoCo runs "
                                                                              "(default results/mujoco/main, the "
                                                                              "sweep); its siblings raw/ and alpha0/, "
                                                                              "where present, give the raw-scale "
                                                                              "reading and the alpha = 0 "
                                                                              "ablation.")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace figure files already in the folder.")] = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the claims as a markdown table.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Every table and figure of the paper, and a claim-by-claim report.

    The full run writes reproduction/, --quick reproduction/quick/ (both ignored by git) unless --out says
    otherwise; --out figures rewrites the committed figures.
    Figure files already there are replaced only with --force.
    """
    if out is not None:  # the folder itself at once, before the paper's modules load (a second under load)
        from tabular_fdiv import outputs

        outputs.output_dir(out, "out", force=force)
    from tabular_fdiv.paper import reproduce

    from . import render

    with render.progress_bar("reproducing") as advance:
        more: dict[str, Any] = {"force": True} if force else {}
        report = reproduce.reproduce_report(**_given(out=out, seed=seed, mujoco_runs=mujoco_runs), quick=quick,
                                            progress=advance, **more)
    if markdown:
        print(render.claims_markdown(report))
    else:
        _show(report, as_json, render.render_reproduce)


def check_cmd(
    claim: Annotated[Optional[list[str]], typer.Option("--claim", help="Claim id (repeatable); default: all.")] = None,
    cases: Annotated[Optional[int], typer.Option("--cases", help="Number of random MDPs (default 200).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the random MDPs (>= 0).")] = None,
    out: Annotated[Optional[str], typer.Option("--out", help="Directory for counterexample files (default "
                                                              "counterexamples/; not an existing file).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace counterexample files already in the folder.")] = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Print the README's summary table.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Check every theorem, lemma and corollary numerically; write counterexamples."""
    if out is not None:  # the folder itself at once, before the checks' modules load
        from tabular_fdiv import outputs

        outputs.output_dir(out, "out", force=force)
    from tabular_fdiv.analysis import check

    from . import render

    with render.progress_bar("checking claims") as advance:
        more: dict[str, Any] = {"force": True} if force else {}
        report = check.check_report(claim, progress=advance, **_given(cases=cases, seed=seed, out=out), **more)
    if markdown:
        print(check.check_markdown(report))
    else:
        _show(report, as_json, render.render_check)


def _print_version(given: bool) -> None:
    if given:
        from tabular_fdiv._version import __version__

        typer.echo(f"fdiv (tabular-fdiv) {__version__}")
        raise typer.Exit()


def options(
    max_memory: Annotated[Optional[str], typer.Option(
        "--max-memory", help="Refuse computations estimated to need more memory than this (e.g. 8GiB, 500MB); "
                             "default: half the memory available.")] = None,
    version: Annotated[bool, typer.Option("--version", is_eager=True, callback=_print_version,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Exact analysis of imitation learning as f-divergence minimisation."""
    from tabular_fdiv import inputs, resources

    resources.set_memory_limit(None if max_memory is None else inputs.size("max-memory", max_memory))


class LazyCommand(typer.core.TyperCommand):
    """A command listed by its name and help alone until something needs more of it.

    The group's help reads only the listing fields (name, help, short help, panel, hidden, deprecated); any
    other attribute (its parameters, its callback: parsing it, invoking it, its own ``--help``) builds the
    real command once with ``build()`` and this object becomes it.
    """

    _LISTING = ("name", "help", "short_help", "epilog", "hidden", "deprecated", "rich_help_panel",
                "rich_markup_mode")

    def __init__(self, listed: Any, build: Callable[[], Any]) -> None:  # no super().__init__: nothing built yet
        for field in self._LISTING:
            self.__dict__[field] = getattr(listed, field, None)
        self.__dict__["_build"] = build

    def get_help_option(self, ctx: Any) -> Any:
        return _plain_help_option(super().get_help_option(ctx))

    def __getattr__(self, attr: str) -> Any:  # only for attributes not set yet: build the real command now
        build = self.__dict__.pop("_build", None)
        if build is None or attr.startswith("__"):
            raise AttributeError(attr)
        self.__dict__.update(vars(build()))
        return getattr(self, attr)


def _listed(fn: Callable[..., Any]) -> Callable[[], None]:
    """A parameterless stand-in for ``fn`` with its name and docstring (what the group's listing shows)."""
    def stand_in() -> None:  # pragma: no cover - replaced by the real command before anything runs
        raise RuntimeError(f"{fn.__name__}: the lazy command was not built")

    stand_in.__name__, stand_in.__doc__ = fn.__name__, fn.__doc__
    return stand_in


class _PlainCoercion:
    """Typer's coercion of one option, without pydantic where the answer needs none.

    Typer builds a pydantic ``TypeAdapter`` for every option of a command before it looks at the value, even
    an option not given (``None``, which it then returns as is), and importing pydantic is a large part of a
    command's start-up.  This stands in for the option's runtime parameter: an option not given is ``None``
    (``()`` if repeatable), exactly typer's answer; a ``str`` option given a string is that string (typer's
    ``str`` adapter returns a string unchanged); anything else goes to typer's own coercion, built then.
    """

    def __init__(self, param: Any) -> None:
        self.param = param
        d = param.type_descriptor
        info = getattr(d, "parameter_info", None)
        self.text = (d.validation_annotation is str and getattr(d, "file_annotation", None) is None
                     and getattr(info, "parser", None) is None)

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        if value is None:
            return () if (param.multiple or param.nargs == -1) else None
        if self.text and isinstance(value, str):
            return value
        if self.param.type_descriptor.validation_annotation is bool and isinstance(value, bool):
            return value  # typer's own rule for flags (its process_value skips coercion there)
        from typer._coercion import build_runtime_param

        real = param._runtime_param = build_runtime_param(param.type_descriptor)
        return real.coerce(value, param=param, ctx=ctx)


def _plain_help_option(option: Any) -> Any:
    if option is not None:
        _plain_coercion([option])
    return option


def _plain_coercion(params: Sequence[Any]) -> None:
    """:class:`_PlainCoercion` for each of typer's options (a typer without these internals is left alone)."""
    for p in params:
        if getattr(p, "_runtime_param", "absent") is None and hasattr(p, "type_descriptor"):
            p._runtime_param = _PlainCoercion(p)


def _problem_command_builder(name: str, fn: Callable[..., Any], without: Sequence[str]) -> Callable[[], Any]:
    def build() -> Any:
        one = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
        one.command(name)(problem_command(fn, without))
        command = typer.main.get_command(one)
        _plain_coercion(command.params)
        return command
    return build


class _LazyGroup(OneLineErrors):
    """The application's group: its problem commands are :class:`LazyCommand` records (built when named)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        _plain_coercion(self.params)
        for name, fn, without in PROBLEM_COMMANDS:
            listed = self.commands.get(name)
            if listed is not None and getattr(listed.callback, "__wrapped_command__", None) is fn:
                self.commands[name] = LazyCommand(listed, _problem_command_builder(name, fn, without))

    def get_help_option(self, ctx: Any) -> Any:
        return _plain_help_option(super().get_help_option(ctx))


def build_app() -> typer.Typer:
    """The application; its problem commands' options are read from the factories' settings records when a
    command line names one (the registry as it is then: a factory registered before that is offered)."""
    from .mujoco import mujoco_app

    new = typer.Typer(cls=_LazyGroup, no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                      help="Exact analysis of imitation learning as f-divergence minimisation.")
    new.callback()(options)
    for name, fn, _ in PROBLEM_COMMANDS:
        stand_in = _listed(fn)
        stand_in.__wrapped_command__ = fn  # type: ignore[attr-defined]
        new.command(name)(stand_in)
    new.command("reproduce")(reproduce_cmd)
    new.command("check")(check_cmd)
    new.add_typer(mujoco_app, name="mujoco")
    return new


app = build_app()


def main() -> None:
    """Console-script entry point."""
    app()
