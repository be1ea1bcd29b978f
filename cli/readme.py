"""The generated tables of the README and the documentation: each sits between markers and is printed by one
command, so it cannot go stale.

In ``README.md`` and every page under ``docs/`` a generated block reads::

    <!-- generated: NAME -->
    ...the table...
    <!-- end generated: NAME -->

and :data:`SECTIONS` says which command prints it.  ``python -m tabular_fdiv_cli.readme --write [NAME ...]``
regenerates blocks in place, in whichever documents hold them; ``--check`` exits 1 and names every block
that differs from what its command prints now (the tests run the check for every block; the claims tables,
which run every experiment, are in the slow suite).  Benchmark rows are not generated: they are timings of
one run and say so.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Section", "SECTIONS", "block", "generate", "check_readme", "write_readme", "README", "DOCS",
           "documents", "documentation_text"]

def checkout() -> Path:
    """The tabular-fdiv checkout whose README and docs/ hold the blocks.

    Next to the package where it runs from a checkout (an editable install); otherwise the working
    folder or the nearest folder above it that holds this project's ``pyproject.toml`` and
    ``README.md`` (a regular install, as CI makes, run from the checkout).  Where neither exists, the
    folder next to the package, whose missing README :func:`main` reports in one line.
    """
    beside = Path(__file__).resolve().parents[1]
    candidates = [beside, *(d for d in (Path.cwd(), *Path.cwd().parents))]
    for root in candidates:
        project = root / "pyproject.toml"
        if (root / "README.md").is_file() and project.is_file() and 'name = "tabular-fdiv"' in project.read_text():
            return root
    return beside


#: The repository's README (of the checkout this runs in: :func:`checkout`).
README = checkout() / "README.md"
#: The documentation site's sources (mkdocs.yml at the root).
DOCS = README.parent / "docs"


def documents() -> list[Path]:
    """The README and every markdown page of the documentation, in a fixed order."""
    return [README, *sorted(p for p in DOCS.rglob("*.md") if p.is_file())]


def documentation_text() -> str:
    """The README and every documentation page as one text (for tests that look for a quoted line)."""
    return "\n\n".join(p.read_text() for p in documents())


@dataclass(frozen=True)
class Section:
    """A generated README block.

    Attributes:
        name: the marker name.
        command: the command that prints it, as the README quotes it.
        produce: returns the block's markdown (what the command prints).
        slow: whether producing it takes minutes (then only the slow tests compare it).
        requires: modules of an optional extra it needs (the tests skip it where they are missing).
    """

    name: str
    command: str
    produce: Callable[[], str]
    slow: bool = False
    requires: tuple[str, ...] = ()


@functools.cache
def _claims_report() -> dict:
    """The full run's claims, computed once per process (both claims tables read them)."""
    from tabular_fdiv.paper.reproduce import reproduce_report

    return reproduce_report(figures=False)


def _claims() -> str:
    from tabular_fdiv_cli.render import claims_markdown

    return claims_markdown(_claims_report())


def claims_compact(report: dict) -> str:
    """The README's claims table: claim, where the paper makes it, what it says, the verdict; one line each."""
    rows = ["| claim | paper | the paper says | verdict |", "|---|---|---|---|"]
    for c in report["claims"]:
        r = c["readings"]
        tied = f", {r['ties']} tied" if r.get("ties") else ""
        held = f" ({r['holds']} of {r['total']} readings{tied})" if r.get("total") else ""
        rows.append(f"| `{c['id']}` | {c['where']} | {c['paper']} | **{c['verdict']}**{held} |")
    return "\n".join(rows)


def _claims_compact() -> str:
    return claims_compact(_claims_report())


#: Terminal width for the commands whose rich tables a page quotes (the same table on every machine).
_COLUMNS = "100"


def _fdiv(*args: str) -> Callable[[], str]:
    """What ``fdiv ARGS`` prints on stdout at :data:`_COLUMNS` columns, as a fenced block with its command."""
    def run() -> str:
        env = {**os.environ, "COLUMNS": _COLUMNS, "TERM": "dumb", "NO_COLOR": "1"}
        done = subprocess.run([sys.executable, "-m", "tabular_fdiv", *args], capture_output=True, text=True,
                              check=True, cwd=README.parent, env=env)
        body = "\n".join(line.rstrip() for line in done.stdout.rstrip("\n").splitlines())
        return f"```text\n$ fdiv {' '.join(args)}\n{body}\n```"
    return run


def _optima(*args: str) -> Callable[[], str]:
    """``fdiv optimize ARGS --json`` as a markdown table: divergence, level, policy, value, certified, nodes
    (the command's own table also gives the seconds each search took, which no two runs share)."""
    def run() -> str:
        done = subprocess.run([sys.executable, "-m", "tabular_fdiv", "optimize", *args, "--json"], capture_output=True,
                              text=True, check=True, cwd=README.parent)
        doc = json.loads(done.stdout)
        rows = ["| divergence | level | optimal policy | value | certified | lower bound | nodes |",
                "|---|---|---|---|---|---|---|"]
        for o in doc["optima"].values():
            rows.append(f"| {o['divergence']} | {o['level']} | `{o.get('policy_name', '-')}` | {o['value']:.6g} | "
                        f"{'yes' if o['certified'] else 'no'} | {o['lower_bound']:.6g} | {o.get('nodes', '-')} |")
        return "\n".join(rows)
    return run


def _switch_points() -> str:
    from tabular_fdiv.paper.h1 import bandit_switch_points, switch_points_markdown

    return switch_points_markdown(bandit_switch_points())


def _check() -> str:
    from tabular_fdiv.analysis.check import check_markdown, check_report

    return check_markdown(check_report(cases=200, seed=0, out=None))


def _dagger() -> str:
    from tabular_fdiv.paper.studies import dagger_markdown

    return dagger_markdown()


def _script(path: str, *args: str) -> Callable[[], str]:
    def run() -> str:
        root = README.parent
        done = subprocess.run([sys.executable, str(root / path), *args], capture_output=True, text=True,
                              check=True, cwd=root)
        return done.stdout
    return run


SECTIONS: dict[str, Section] = {s.name: s for s in (
    Section("claims", "fdiv reproduce --markdown", _claims, slow=True),
    Section("claims-compact", "fdiv reproduce --json (claim, where, paper, verdict)", _claims_compact, slow=True),
    Section("h1-bandit", "python examples/h1_tables.py bandit", _script("examples/h1_tables.py", "bandit")),
    Section("h1-gridworld-optima", "python examples/h1_tables.py gridworld",
            _script("examples/h1_tables.py", "gridworld")),
    Section("h1-large", "python examples/h1_large.py --from-jsonl results/h1_large/run-60s.jsonl",
            _script("examples/h1_large.py", "--from-jsonl", "results/h1_large/run-60s.jsonl")),
    Section("switch-points", "fdiv sweep --env bandit --exact --divergence rkl,js,kl --noise NOISE", _switch_points),
    Section("check", "fdiv check --cases 200 --seed 0 --markdown", _check),
    Section("gridworld-readings", "python examples/gridworld_readings.py", _script("examples/gridworld_readings.py")),
    Section("h2", "python examples/h2_table.py", _script("examples/h2_table.py"), slow=True),
    Section("h3-basins", "python examples/h3_table.py --basins", _script("examples/h3_table.py", "--basins")),
    # the kernel benchmark (issue 26): one recorded run, rendered (a new run is a new file)
    Section("benchmarks-kernel", "python benchmarks/kernel.py --from-json results/benchmarks/kernel.json",
            _script("benchmarks/kernel.py", "--from-json", "results/benchmarks/kernel.json")),
    Section("benchmarks-kernel-summary",
            "python benchmarks/kernel.py --from-json results/benchmarks/kernel.json --summary",
            _script("benchmarks/kernel.py", "--from-json", "results/benchmarks/kernel.json", "--summary")),
    Section("mujoco", "python examples/mujoco_table.py", _script("examples/mujoco_table.py")),
    Section("dagger", "python -m tabular_fdiv.paper.studies dagger", _dagger),
    # appendix E's dre-guarantee-limit counterexample run at seed 1 (docs/reproduce/appendix.md; seed 0's
    # numbers are quoted in the prose and checked by tests/test_readings.py)
    Section("appendix-dre-seed1", "fdiv train --env bandit --algo dre --samples 100000 --seed 1",
            _fdiv("train", "--env", "bandit", "--algo", "dre", "--samples", "100000", "--seed", "1")),
    # the README's five commands (two of them also in the tutorials, whose own blocks run when the site is built)
    Section("readme-bandit", "fdiv enumerate --env bandit --eps 0.28 --divergence rkl,js,kl",
            _fdiv("enumerate", "--env", "bandit", "--eps", "0.28", "--divergence", "rkl,js,kl")),
    Section("readme-switch", "fdiv sweep --env bandit --exact --divergence rkl,js,kl --noise uniform",
            _fdiv("sweep", "--env", "bandit", "--exact", "--divergence", "rkl,js,kl", "--noise", "uniform")),
    Section("readme-landscape", "fdiv landscape --env bandit --divergence rkl,js,kl",
            _fdiv("landscape", "--env", "bandit", "--divergence", "rkl,js,kl")),
    Section("tutorial-divergence", "fdiv divergence --mdp examples/two_paths.json --learner left",
            _fdiv("divergence", "--mdp", "examples/two_paths.json", "--learner", "left")),
    Section("tutorial-certify-optimize", "fdiv optimize --env gridworld --divergence rkl,js --json",
            _optima("--env", "gridworld", "--divergence", "rkl,js")),
)}

_BLOCK = "<!-- generated: {name} -->\n{body}\n<!-- end generated: {name} -->"


def block(text: str, name: str) -> str | None:
    """The body of block ``name`` in ``text`` (``None`` if it has none)."""
    m = re.search(rf"<!-- generated: {re.escape(name)} -->\n(?:(.*?)\n)?<!-- end generated: {re.escape(name)} -->",
                  text, flags=re.S)
    return None if m is None else (m.group(1) or "")


def generate(name: str) -> str:
    """What the block's command prints now (stripped of trailing blank lines)."""
    return SECTIONS[name].produce().rstrip("\n")


def _blocks_in(names: list[str], texts: dict[str, str]) -> dict[str, str]:
    bad = {}
    for name in names:
        held = {doc: body for doc, text in texts.items() if (body := block(text, name)) is not None}
        if not held:
            bad[name] = "no generated block in the README or docs/"
            continue
        want = generate(name)
        stale = [doc for doc, body in held.items() if body != want]
        if stale:
            bad[name] = f"{', '.join(stale)}: differs from `{SECTIONS[name].command}`"
    return bad


def check_readme(names: list[str] | None = None, text: str | None = None) -> dict[str, str]:
    """``{name: why}`` for every block that is missing or differs from its command's output.

    A block may sit in the README or any page under ``docs/`` (each copy is checked); ``text`` checks
    that one text instead (a block missing from it is missing).
    """
    if text is not None:
        texts = {"the text": text}
    else:
        texts = {str(p.relative_to(README.parent)): p.read_text() for p in documents()}
    return _blocks_in(names or list(SECTIONS), texts)


def write_readme(names: list[str] | None = None) -> list[str]:
    """Regenerate the named blocks (default: every one) in place, in every document that holds them; returns
    the names rewritten."""
    texts = {p: p.read_text() for p in documents()}
    done = []
    for name in names or list(SECTIONS):
        holders = [p for p, t in texts.items() if block(t, name) is not None]
        if not holders:
            raise SystemExit(f"no block '<!-- generated: {name} -->' to fill in the README or docs/")
        body = generate(name)
        pattern = rf"<!-- generated: {re.escape(name)} -->\n(?:.*?\n)?<!-- end generated: {re.escape(name)} -->"
        for p in holders:
            texts[p] = re.sub(pattern, lambda _m: _BLOCK.format(name=name, body=body), texts[p], count=1, flags=re.S)
        done.append(name)
    for p, t in texts.items():
        if p.read_text() != t:
            p.write_text(t)
    return done


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"blocks (default: all): {', '.join(SECTIONS)}")
    ap.add_argument("--write", action="store_true", help="regenerate the blocks in place")
    ap.add_argument("--check", action="store_true", help="exit 1 if a block differs from its command's output")
    args = ap.parse_args(argv)
    if not README.is_file():  # an installed wheel: the documents live in the checkout only
        print(f"error: readme: no tabular-fdiv checkout here or above; the generated blocks are checked in a checkout "
              f"(got {str(README)!r})", file=sys.stderr)
        raise SystemExit(2)
    unknown = [n for n in args.names if n not in SECTIONS]
    if unknown:
        raise SystemExit(f"names: unknown block {unknown[0]!r} (known: {', '.join(SECTIONS)})")
    if args.write:
        print("rewrote: " + ", ".join(write_readme(args.names or None)))
    else:
        bad = check_readme(args.names or None)
        for name, why in bad.items():
            print(f"{name}: {why}")
        if bad:
            raise SystemExit(1)
        print("every block matches its command")


if __name__ == "__main__":
    main()
