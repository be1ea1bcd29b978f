"""Rendering of report dicts: rich tables for people, one JSON document for programs."""

from __future__ import annotations

import json
import math
from typing import Any

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from .reports import jsonable

#: Policies a best-policies table prints (``--top`` up to the class size: the rest in ``--json``).
MAX_TABLE_POLICIES = 500
#: Arrows for the usual grid action labels.
ARROWS = {"up": "\u2191", "right": "\u2192", "down": "\u2193", "left": "\u2190"}

__all__ = ["write_json_file", "progress_bar", "render_check", "emit_json", "fmt", "render_enumerate", "render_sweep",
           "render_occupancy", "render_divergence", "render_summary"]


def emit_json(report: dict[str, Any]) -> None:
    """The report as one JSON document on stdout (infinities as the string "inf")."""
    print(json.dumps(jsonable(report), indent=2, allow_nan=False))


def fmt(v: Any) -> str:
    """A number for a table cell: 6 significant digits, ``inf`` spelled out."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.6g}"


def write_json_file(doc: dict[str, Any], dest: Any, *, force: bool = False) -> None:
    """Write ``doc`` as JSON through the one writer: ``dest`` a checked
    :class:`~tabular_fdiv.outputs.Destination` or a path (checked now; never over an existing file unless
    ``force``; nothing half-written)."""
    from tabular_fdiv import outputs

    if not isinstance(dest, outputs.Destination):
        dest = outputs.output_file(dest, "out", force=force)
    dest.write_json(jsonable(doc), indent=1)


def _describe(report: dict[str, Any]) -> str:
    p = report["problem"]
    desc = ", ".join(f"{k}={v}" for k, v in p["settings"].items() if v is not None and v != [] and v != ())
    return f"[bold]{p['kind']}[/bold] {p['name']} ({desc})"


def _grid(actions: dict[str, str], layout: dict[str, Any]) -> str:
    """The grid as text: an arrow (or the action's first letter) per cell, marks as letters, the start bold."""
    marks = {int(s): m for s, m in layout["marks"]}
    states = layout["states"]
    lines = []
    for r in range(layout["rows"]):
        cells = []
        for c in range(layout["cols"]):
            s = r * layout["cols"] + c
            if s in marks:
                cells.append(marks[s])
                continue
            a = actions.get(states[s], "?")
            arrow = ARROWS.get(a, a[:1])
            cells.append(f"[bold]{arrow}[/bold]" if s == layout["start"] else arrow)
        lines.append(" ".join(cells))
    return "\n".join(lines)


def render_enumerate(report: dict[str, Any], console: Console) -> None:
    """Each divergence's optimum (gridworld: as an arrow grid) and the best policies."""
    console.print(f"{_describe(report)}; level {report['level']}; {report['n_policies']} policies")
    small = report["n_policies"] == len(report["policies"]) and report["n_policies"] <= 8
    grid = "layout" in report and "actions" in next(iter(report["optimal"].values()))
    opt = Table(title="D_f(expert, policy) and the optimal policy per divergence")
    opt.add_column("divergence")
    if small:
        for p in report["policies"]:
            opt.add_column(p["name"], justify="right")
    opt.add_column("optimal")
    opt.add_column("value", justify="right")
    opt.add_column("ties", justify="right")
    if grid:
        opt.add_column("start")
        opt.add_column("actions (start bold)")
    for k, e in report["optimal"].items():
        row = [k]
        if small:
            row += [fmt(p["divergences"][k]) for p in report["policies"]]
        row += [e["policy"], fmt(e["value"]), str(e["n_ties"])]
        if grid:
            row += [e.get("start_action", "-"), _grid(e["actions"], report["layout"])]
        opt.add_row(*row)
    console.print(opt)
    if not small:
        keys = list(report["optimal"])
        shown = report["policies"][:MAX_TABLE_POLICIES]  # a table of 65,536 rows took minutes; --json has all
        more = f"; the first {len(shown)} shown, --json lists all" if len(shown) < len(report["policies"]) else ""
        table = Table(title=f"best policies ({len(report['policies'])} of {report['n_policies']}{more})")
        table.add_column("policy")
        for k in keys:
            table.add_column(k, justify="right")
        for p in shown:
            table.add_row(p["name"], *(f"{p['divergences'][k]:.4g}" if k in p["divergences"] else "-"
                                       for k in keys))
        console.print(table)


def render_optimize(report: dict[str, Any], console: Console) -> None:
    """Per divergence: the optimum, its certificate, and (grids) its actions."""
    console.width = max(console.width, 120)
    kind = "time-indexed" if report["time_indexed"] else "stationary"
    console.print(f"{_describe(report)}; level {report['level']}; {kind} {report['class']} policies")
    table = Table(title="global optimum per divergence (value: the engine's exact value of the policy)")
    for col in ("divergence", "value", "certified", "lower bound", "policy", "nodes", "seconds"):
        table.add_column(col, justify="right" if col in ("value", "lower bound", "nodes", "seconds") else "left")
    grid = "layout" in report
    if grid:
        table.add_column("actions (start bold)")
    for key, o in report["optima"].items():
        row = [key, fmt(o["value"]), "yes" if o["certified"] else "[red]no[/red]", fmt(o["lower_bound"]),
               _short(o.get("policy_name")), str(o["nodes"]), f"{o['seconds']:.2f}"]
        if grid:
            small = report["layout"]["cols"] <= MAX_TABLE_STATES
            row.append(_grid(o["actions"], report["layout"]) if "actions" in o and small else "-")
        table.add_row(*row)
    console.print(table)
    for key, o in report["optima"].items():
        for field, why in o.get("omitted", {}).items():
            console.print(f"{key} {field}: not printed ({why})")
    if "npz" in report:
        console.print(f"arrays written to {report['npz']['path']}")


def render_estimate(report: dict[str, Any], console: Console) -> None:
    """True and estimated divergence per policy (the first 20), and the per-divergence summary."""
    console.print(f"{_describe(report)}: {report['estimator']} estimator, N = {report['samples']} "
                  f"{report['mode']} pairs, R = {report['repeats']}, seed {report['seed']}; "
                  f"{report['n_policies']} of {report['class_size']} policies")
    table = Table(title="true against estimated divergence")
    for col in ("policy", "divergence", "true", "estimate mean", "estimate std", "preferred"):
        table.add_column(col, justify="right" if col in ("true", "estimate mean", "estimate std") else "left")
    shown: dict[str, int] = {}
    for r in report["results"]:
        shown[r["divergence"]] = shown.get(r["divergence"], 0) + 1
        if shown[r["divergence"]] > 20:
            continue
        table.add_row(r["policy"], r["divergence"], fmt(r["true"]), fmt(r["estimate_mean"]), fmt(r["estimate_std"]),
                      "yes" if r["policy"] in report["preferred"][r["divergence"]] else "")
    console.print(table)
    summ = Table(title="bias of the estimates (relative to the truth; negative: underestimation)")
    for col in ("divergence", "mean relative bias", "preferred policies", "share underestimated", "infinite estimates"):
        summ.add_column(col, justify="left" if col == "divergence" else "right")
    for k, v in report["summary"].items():
        summ.add_row(k, fmt(v["mean_relative_bias"]), fmt(v["preferred_mean_relative_bias"]),
                     fmt(v["share_underestimated"]), str(v["infinite_estimates"]))
    console.print(summ)


def render_landscape(report: dict[str, Any], console: Console) -> None:
    """Local minima per divergence."""
    extra = f", mapping {report['mapping']}" if report.get("mapping") else (
        ", slice through the start state" if report["dim"] > 1 else "")
    console.print(f"{_describe(report)}{extra}; {len(report['theta'])} angles; level {report['level']}")
    table = Table(title="local minima of the exact divergence")
    for col in ("divergence", "theta", "value", "kind", "mode", "mode share"):
        table.add_column(col, justify="right" if col in ("theta", "value", "mode share") else "left")
    for k, mins in report["local_minima"].items():
        for m in sorted(mins, key=lambda m: m["value"]):
            table.add_row(k, f"{m['theta']:.4f}", fmt(m["value"]), m["kind"] or "-", m["mode"] or "-", fmt(m["share"]))
    console.print(table)


def render_train(report: dict[str, Any], console: Console) -> None:
    """The learning curve (every tenth iteration) and the outcome."""
    table = Table(title=f"{report['algo']} on {report['env']} (seed {report['seed']}): exact divergences")
    keys = list(report["iterations"][0]["divergences"])
    table.add_column("iteration", justify="right")
    for k in keys:
        table.add_column(k, justify="right")
    rows = report["iterations"]
    step = max(1, len(rows) // 10)
    for r in rows[::step] + ([rows[-1]] if (len(rows) - 1) % step else []):
        table.add_row(str(r["iteration"]), *(fmt(r["divergences"][k]) for k in keys))
    console.print(table)
    if report["collapsed"] is not None:
        verdict = f"collapsed onto {report['mode']}" if report["collapsed"] else "not collapsed"
        console.print(f"final policy: {verdict} (mode share {report['share']:.3f})")
    if report["extras"]:
        ex = report["extras"]
        console.print("interactive DRE: " + ", ".join(f"{k} = {fmt(v)}" for k, v in ex.items()
                                                      if isinstance(v, float)))
        if "regret_sublinear" in ex:
            says = {True: "yes", False: "no", None: "too few iterations to tell"}[ex["regret_sublinear"]]
            console.print(f"epsilon_class is {ex['epsilon_class_sign']}; follow-the-leader's regret sublinear: {says}")
        if ex.get("bound_holds") is False:
            console.print(f"[bold red]warning:[/bold red] the bound is violated: best_rkl {fmt(ex['best_rkl'])} > "
                          f"bound {fmt(ex['bound'])} (the bound omits the theorem's o(N)/N and follow-the-leader's "
                          f"regret per round is {fmt(ex['regret_per_round'][-1])}; with it: "
                          f"{fmt(ex['bound_with_regret'])})")


def render_h3(report: dict[str, Any], console: Console) -> None:
    """The share of collapsed runs per algorithm."""
    kind = "exact" if report["exact"] else "sampled"
    table = Table(title=f"H3 on {report['env']}: {report['seeds']} runs each, {report['iterations']} iterations, "
                        f"{kind} updates")
    for col in ("algorithm", "collapsed", "modes"):
        table.add_column(col)
    for algo, r in report["results"].items():
        modes = ", ".join(f"{m}: {n}" for m, n in r["modes"].items()) or "-"
        table.add_row(algo, "-" if r["collapsed"] is None else f"{r['collapsed']:.0%}", modes)
    console.print(table)


def render_sweep(report: dict[str, Any], console: Console) -> None:
    """Per divergence: every policy's value (small classes) and the optimum, against eps; or the exact switch points."""
    if report.get("exact"):
        lo, hi = report["domain"]
        console.print(f"[bold]{report['env']}[/bold]: the optimum of {{{', '.join(report['policies'])}}} against eps0")
        table = Table(title=f"exact switch points over eps0 in [{lo:g}, {hi:g}] ({report['level']} level, "
                            "root finding to 1e-12); ties joined by =")
        for col in ("noise", "divergence", "switch points: eps0 (from -> to)", "optimum per interval"):
            table.add_column(col)
        for model, by_key in report["noise"].items():
            for key, r in by_key.items():
                sw = "\n".join(f"{s['eps']:.12f} ({s['from']} -> {s['to']})" for s in r["switch_points"]) or "none"
                parts = ["=".join(r["intervals"][0]["tied"])]
                for s, i in zip(r["switch_points"], r["intervals"][1:]):
                    parts += [f"{s['eps']:.6f}", "=".join(i["tied"])]
                table.add_row(model, key, sw, " | ".join(parts))
        console.print(table)
        return
    console.print(_describe(report))
    for k, best in report["optimal"].items():
        values = report["values"].get(k, {})
        table = Table(title=f"{k}: D_f(expert, policy) against the control noise eps (the paper's eps0 on the "
                            "bandit, eps1 on the gridworld); optimum marked *")
        table.add_column("eps", justify="right")
        for n in values:
            table.add_column(n, justify="right")
        table.add_column("optimum")
        table.add_column("value", justify="right")
        for i, e in enumerate(report["eps"]):
            table.add_row(f"{e:.4g}", *(fmt(v[i]) + ("*" if n == best[i] else "") for n, v in values.items()),
                          best[i], fmt(report["optimal_values"][k][i]))
        console.print(table)


#: States shown in a per-state table (the busiest ones beyond it).
MAX_TABLE_STATES = 40


def render_occupancy(report: dict[str, Any], console: Console) -> None:
    """Per-time, average state and state-action distributions."""
    states, actions = report["states"], report["actions"]
    rho = report["state"]
    if len(states) > MAX_TABLE_STATES:  # a table per state is unreadable: the busiest states
        order = sorted(range(len(states)), key=lambda s: -rho[s])[:MAX_TABLE_STATES]
        console.print(f"{len(states)} states: the {MAX_TABLE_STATES} with the most mass under rho(s) are shown "
                      "(--json prints every state; --npz FILE writes every array)")
    else:
        order = list(range(len(states)))
    if report.get("state_per_time") is not None:
        t1 = Table(title="state distribution per time rho_t(s)")
        t1.add_column("t", justify="right")
        for s in order:
            t1.add_column(states[s], justify="right")
        for t, row in enumerate(report["state_per_time"]):
            t1.add_row(str(t), *(fmt(row[s]) for s in order))
        console.print(t1)
    for key, why in report.get("omitted", {}).items():
        console.print(f"{key}: not printed ({why})")
    t2 = Table(title="average state rho(s) and state-action rho(s, a)")
    t2.add_column("state")
    t2.add_column("rho(s)", justify="right")
    for a in actions:
        t2.add_column(f"rho(s, {a})", justify="right")
    for s in order:
        t2.add_row(states[s], fmt(rho[s]), *(fmt(v) for v in report["state_action"][s]))
    console.print(t2)
    if "npz" in report:
        console.print(f"arrays written to {report['npz']['path']}")


def render_divergence(report: dict[str, Any], console: Console) -> None:
    """Every divergence at three levels."""
    levels = ("trajectory", "state_action", "state")
    keys = list(report["state_action"])
    table = Table(title="D_f(expert, learner)")
    table.add_column("divergence")
    for lv in levels:
        table.add_column(lv, justify="right")
    estimates = report.get("trajectory_estimates", {})
    for k in keys:
        cells = [fmt(report[lv][k]) for lv in levels]
        if k in estimates:
            lo, hi = estimates[k]["ci95"]
            cells[0] = f"~{fmt(report['trajectory'][k])} [{fmt(lo)}, {fmt(hi)}]"
        table.add_row(k, *cells)
    console.print(table)
    if estimates:
        n = next(iter(estimates.values()))["mc_samples"]
        console.print(f"~: Monte Carlo estimate from {n} trajectories with a 95% interval "
                      "(too many trajectories to enumerate); every other value is exact.")


@contextmanager
def progress_bar(label: str) -> Iterator[Callable[..., None]]:
    """Progress on stderr; yields ``advance(done, total, stage=None)``.

    On a terminal: a rich bar whose fraction is ``done / total`` (the work the
    library reports as it finishes), with the current stage and the time left.
    Elsewhere (a pipe, a log file, a test runner): one line per finished stage
    and one when the work is done, never a bar frame (rich would print its last
    frame, a blank line ahead of any error line).  Nothing when the block ends
    with an error, so an error stays the only line.
    """
    import sys
    import time

    console = Console(stderr=True)
    t0 = time.perf_counter()
    if console.is_terminal:
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      TimeRemainingColumn(), console=console, transient=True) as bar:
            task = bar.add_task(label, total=None)

            def advance(done: int, total: int, stage: str | None = None) -> None:
                bar.update(task, completed=done, total=total, description=f"{label}: {stage}" if stage else label)

            yield advance
        return
    state: dict[str, Any] = {"stage": None, "done": 0, "total": 0}

    def line(text: str) -> None:
        sys.stderr.write(f"{label}: {text} ({time.perf_counter() - t0:.1f} s)\n")

    def advance(done: int, total: int, stage: str | None = None) -> None:  # type: ignore[no-redef]
        if state["stage"] is not None and stage != state["stage"]:
            line(f"{state['stage']} done, {state['done']} of {state['total']}")
        state.update(stage=stage, done=done, total=total)

    yield advance
    if state["total"]:
        line(f"{state['stage'] + ' ' if state['stage'] else ''}done, {state['done']} of {state['total']}")


def render_check(report: dict[str, Any], console: Console) -> None:
    """One row per (claim, divergence)."""
    console.width = max(console.width, 132)  # nine columns: wider than a default pipe
    table = Table(title=f"paper's statements checked on {report['cases']} random MDPs + the paper's "
                        f"environments (seed {report['seed']})")
    table.add_column("claim", no_wrap=True)
    table.add_column("divergence", no_wrap=True)
    table.add_column("cases", justify="right")
    table.add_column("verdict", no_wrap=True)
    table.add_column("max violation", justify="right")
    table.add_column("min slack", justify="right")
    table.add_column("counterexample")
    for c in report["claims"]:
        verdict = "[green]holds[/green]" if c["holds"] else (
            "[red]FAILS[/red] (claimed)" if c["claimed"] else "fails (not claimed)")
        table.add_row(c["id"], c["divergence"] or "-", str(c["cases"]), verdict, f"{c['max_violation']:.2g}",
                      "-" if c["min_slack"] is None else f"{c['min_slack']:.2g}", c["counterexample"] or "-")
    console.print(table)


def claims_markdown(report: dict[str, Any]) -> str:
    """The claims as a markdown table (the README's)."""
    rows = ["| claim | where | the paper says | we measured | readings | where it holds | verdict | command |",
            "|---|---|---|---|---|---|---|---|"]
    for c in report["claims"]:
        r = c["readings"]
        ties = f", {r['ties']} tied" if r.get("ties") else ""
        rows.append(f"| `{c['id']}` | {c['where']} | {c['paper']} | {c['measured']} | "
                    f"{r['holds']} of {r['total']}{ties} | {c['where_holds']} | **{c['verdict']}** | "
                    f"`{c['command']}` |")
    return "\n".join(rows)


#: What we measured, cut to this many characters in the terminal's claims table (in full: --json, --markdown).
MEASURED_CHARS = 72


def render_reproduce(report: dict[str, Any], console: Console) -> None:
    """Figures written and the claims table, within the console's width (80 columns fit).

    Long cells wrap; what we measured is cut to :data:`MEASURED_CHARS` characters; the paper's statement,
    where each claim holds and its command are left to ``--json`` and ``--markdown``, which carry every
    field in full.
    """
    for f in report["figures"]:
        console.print(f"wrote {', '.join(f['paths'])}", overflow="fold")
    if report.get("report_html"):
        console.print(f"wrote {report['report_html']} (the whole run on one page)", overflow="fold")
    table = Table(title="the paper's claims, measured", expand=True,
                  caption="in full (statements, where each holds, commands): --json or --markdown")
    table.add_column("claim", overflow="fold", ratio=3, min_width=10)
    table.add_column("where", overflow="fold", ratio=2, min_width=8)
    table.add_column("we measured", overflow="fold", ratio=5, min_width=12)
    table.add_column("readings", overflow="fold", max_width=10)
    table.add_column("verdict", overflow="fold", max_width=16)
    colour = {"holds": "green", "holds under the default reading": "green", "partly": "yellow",
              "does not hold": "red", "not run": "dim", "undecided": "dim"}
    for c in report["claims"]:
        r = c["readings"]
        table.add_row(c["id"], c["where"], _short(c["measured"], MEASURED_CHARS),
                      f"{r['holds']} of {r['total']}" + (f", {r['ties']} tied" if r.get("ties") else ""),
                      f"[{colour.get(c['verdict'], 'white')}]{c['verdict']}[/]")
    console.print(table)


def render_summary(doc: dict[str, Any], console: Console, title: str) -> None:
    """A flat report (``fdiv mujoco``'s) as a two-column table, one row per field."""
    table = Table(title=title)
    table.add_column("field")
    table.add_column("value", overflow="fold")
    for k, v in doc.items():
        if isinstance(v, (list, tuple)):
            cell = "\n".join(fmt(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else str(x) for x in v)
        elif v is None:
            cell = "-"
        elif isinstance(v, float):
            cell = fmt(v) if not math.isnan(v) else "-"
        else:
            cell = str(v)
        table.add_row(k.replace("_", " "), cell)
    console.print(table)


def _short(name: str | None, width: int = 60) -> str:
    """A policy name for a table cell: ``-`` when there is none, cut to ``width`` characters."""
    if not name:
        return "-"
    return name if len(name) <= width else name[: width - 1] + "…"
