"""The README's generated tables: each sits between markers and is printed by one command, so it cannot go stale.

In ``README.md`` a generated block reads::

    <!-- generated: NAME -->
    ...the table...
    <!-- end generated: NAME -->

and :data:`SECTIONS` says which command prints it.  ``python -m tabular_fdiv_cli.readme --write [NAME ...]``
regenerates blocks in place; ``--check`` exits 1 and names every block that differs from what its command
prints now (the tests run the check for every block; the full claims table, which runs every experiment, is
in the slow suite).  Benchmark rows are not generated: they are timings of one run and say so.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Section", "SECTIONS", "block", "generate", "check_readme", "write_readme", "README"]

#: The repository's README (next to the package).
README = Path(__file__).resolve().parents[2] / "README.md"


@dataclass(frozen=True)
class Section:
    """A generated README block.

    Attributes:
        name: the marker name.
        command: the command that prints it, as the README quotes it.
        produce: returns the block's markdown (what the command prints).
        slow: whether producing it takes minutes (then only the slow tests compare it).
    """

    name: str
    command: str
    produce: Callable[[], str]
    slow: bool = False


def _claims() -> str:
    from tabular_fdiv_cli.render import claims_markdown

    from tabular_fdiv.paper.reproduce import reproduce_report

    return claims_markdown(reproduce_report(figures=False))


def _switch_points() -> str:
    from tabular_fdiv.paper.h1 import bandit_switch_points, switch_points_markdown

    return switch_points_markdown(bandit_switch_points())


def _check() -> str:
    from tabular_fdiv.analysis.check import check_markdown, check_report

    return check_markdown(check_report(cases=200, seed=0))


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
    Section("mujoco", "python examples/mujoco_table.py", _script("examples/mujoco_table.py")),
    Section("dagger", "python -m tabular_fdiv.paper.studies dagger", _dagger),
)}

_BLOCK = "<!-- generated: {name} -->\n{body}\n<!-- end generated: {name} -->"


def block(text: str, name: str) -> str | None:
    """The body of block ``name`` in ``text`` (``None`` if it has none)."""
    m = re.search(rf"<!-- generated: {re.escape(name)} -->\n(.*?)\n<!-- end generated: {re.escape(name)} -->",
                  text, flags=re.S)
    return None if m is None else m.group(1)


def generate(name: str) -> str:
    """What the block's command prints now (stripped of trailing blank lines)."""
    return SECTIONS[name].produce().rstrip("\n")


def check_readme(names: list[str] | None = None, text: str | None = None) -> dict[str, str]:
    """``{name: why}`` for every block that is missing or differs from its command's output."""
    text = README.read_text() if text is None else text
    bad = {}
    for name in names or list(SECTIONS):
        have = block(text, name)
        if have is None:
            bad[name] = "no generated block in the README"
        elif have != generate(name):
            bad[name] = f"differs from `{SECTIONS[name].command}`"
    return bad


def write_readme(names: list[str] | None = None) -> list[str]:
    """Regenerate the named blocks (default: every one) in place; returns the names rewritten."""
    text = README.read_text()
    done = []
    for name in names or list(SECTIONS):
        body = generate(name)
        if block(text, name) is None:
            raise SystemExit(f"README: no block '<!-- generated: {name} -->' to fill")
        pattern = rf"<!-- generated: {re.escape(name)} -->\n.*?\n<!-- end generated: {re.escape(name)} -->"
        text = re.sub(pattern, lambda _m: _BLOCK.format(name=name, body=body), text, count=1, flags=re.S)
        done.append(name)
    README.write_text(text)
    return done


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"blocks (default: all): {', '.join(SECTIONS)}")
    ap.add_argument("--write", action="store_true", help="regenerate the blocks in place")
    ap.add_argument("--check", action="store_true", help="exit 1 if a block differs from its command's output")
    args = ap.parse_args(argv)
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
