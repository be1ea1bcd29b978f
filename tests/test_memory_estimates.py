"""Every command's memory estimate against its measured peak (issue 23, item 3).

Each case runs one command in process (``CliRunner``, ``--json``) under
:mod:`tracemalloc` (which sees numpy's allocations) and records every estimate
:func:`tabular_fdiv.resources.require` is asked (:func:`~tabular_fdiv.resources.recorded_estimates`).
The largest estimate must lie within a factor of 2 of the peak traced above the
baseline at the start of the command: ``peak / 2 <= estimate <= 2 * peak``.
The grid uses sizes at which the arrays dominate the peak (gridworld rows, cols,
horizon; samples, points, seeds, iterations); the largest cases are marked slow.
"""

from __future__ import annotations

import gc
import tracemalloc
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tabular_fdiv.resources import recorded_estimates
from tabular_fdiv_cli import app

runner = CliRunner()

GRID = "--env gridworld"


def _grid(rows: int, cols: int, horizon: int) -> str:
    return f"{GRID} --rows {rows} --cols {cols} --horizon {horizon}"


#: (family, id, arguments); ``{out}`` is replaced by a fresh path in the test's folder.
CASES: list[tuple[str, str, str]] = [
    ("enumerate", "3x3-T40", "enumerate --env gridworld --horizon 40"),
    ("enumerate", "3x3-T80", "enumerate --env gridworld --horizon 80"),
    ("sweep", "3x3-T10-steps2", "sweep --env gridworld --horizon 10 --steps 2"),
    ("sweep", "3x3-T40-steps4", "sweep --env gridworld --horizon 40 --steps 4"),
    ("occupancy", "30x30-T40", f"occupancy {_grid(30, 30, 40)}"),
    ("occupancy", "40x40-T80", f"occupancy {_grid(40, 40, 80)}"),
    ("divergence", "20x20-T40", f"divergence {_grid(20, 20, 40)} --learner uniform"),
    ("divergence", "30x30-T80", f"divergence {_grid(30, 30, 80)} --learner uniform"),
    ("optimize", "3x3-T40", "optimize --env gridworld --horizon 40 --divergence kl --class stochastic --time-indexed"),
    ("optimize", "5x5-T40", f"optimize {_grid(5, 5, 40)} --divergence kl --class stochastic --time-indexed"),
    ("optimize", "10x10-T5", f"optimize {_grid(10, 10, 5)} --divergence js --class stochastic --time-indexed"),
    ("estimate", "3x3-N2000", "estimate --env gridworld --horizon 20 --samples 2000 --repeats 20 --max-policies 50"),
    ("estimate", "3x3-N8000", "estimate --env gridworld --horizon 20 --samples 8000 --repeats 20 --max-policies 50"),
    ("landscape", "10x10-P200", f"landscape {_grid(10, 10, 20)} --points 200"),
    ("landscape", "15x15-P400", f"landscape {_grid(15, 15, 20)} --points 400"),
    ("train", "20x20-T80", f"train {_grid(20, 20, 80)} --algo rkl-vim --iterations 50"),
    ("train", "30x30-T80", f"train {_grid(30, 30, 80)} --algo rkl-vim --iterations 50"),
    ("h3", "10x10-S5", f"h3 {_grid(10, 10, 20)} --seeds 5 --iterations 50"),
    ("h3", "15x15-S10", f"h3 {_grid(15, 15, 20)} --seeds 10 --iterations 50"),
    ("export", "30x30", f"export {GRID} --rows 30 --cols 30 --out {{out}}"),
    ("export", "45x45", f"export {GRID} --rows 45 --cols 45 --out {{out}}"),
]

#: Cases that take several seconds under tracemalloc.
SLOW: set[str] = {"export-45x45", "h3-15x15-S10", "sweep-3x3-T40-steps4", "train-30x30-T80", "divergence-30x30-T80",
                  "occupancy-40x40-T80"}
#: Cases whose estimate is known to be off, with the measured ratio (estimate / peak): none.
XFAIL: dict[str, str] = {}


def _params() -> list:
    out = []
    for family, ident, args in CASES:
        key = f"{family}-{ident}"
        marks = []
        if key in SLOW:
            marks.append(pytest.mark.slow)
        if key in XFAIL:
            marks.append(pytest.mark.xfail(strict=True, reason=XFAIL[key]))
        out.append(pytest.param(args, id=key, marks=marks))
    return out


def _measure(argv: list[str]) -> tuple[int, float, list[tuple[str, float, str]], str]:
    """(exit code, traced peak in bytes above the start, the recorded estimates, output)."""
    gc.collect()
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        with recorded_estimates() as record:
            result = runner.invoke(app, argv)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    return result.exit_code, float(peak), record, result.output


@pytest.fixture(scope="module")
def warm() -> None:
    """Import and cache what every command needs once, so one-off imports do not count as a command's peak."""
    for args in ("enumerate --env bandit --json", "optimize --env bandit --divergence tv --json",
                 # the convex programs' first solve (cvxpy's cone paths, the solver) once, so a case run alone
                 # (-k, or first on its worker) measures its program, not those imports (0.39 alone before)
                 "optimize --env bandit --divergence kl --class stochastic --time-indexed --json",
                 "optimize --env bandit --divergence js --class stochastic --time-indexed --json",
                 "estimate --env bandit --samples 10 --repeats 2 --json", "landscape --env bandit --points 8 --json",
                 "train --env bandit --algo rkl-vim --iterations 2 --json",
                 "h3 --env bandit --seeds 2 --iterations 2 --json", "sweep --env bandit --steps 2 --json",
                 "occupancy --env bandit --json", "divergence --env bandit --learner uniform --json"):
        assert runner.invoke(app, args.split()).exit_code == 0, args


@pytest.mark.parametrize("args", _params())
def test_estimate_within_a_factor_of_two_of_the_peak(args: str, warm: None, tmp_path: Path) -> None:
    argv = args.format(out=tmp_path / "mdp.json").split()
    if argv[0] != "export":
        argv.append("--json")
    code, peak, record, output = _measure(argv)
    assert code == 0, output[-2000:]
    assert record, f"{argv[0]}: no memory estimate was made"
    parameter, estimate, what = max(record, key=lambda r: r[1])
    ratio = estimate / peak
    print(f"{args}: estimate {estimate / 1e6:.2f} MB, peak {peak / 1e6:.2f} MB, ratio {ratio:.2f} "
          f"({parameter}: {what})")
    assert peak / 2 <= estimate <= 2 * peak, (
        f"{argv[0]}: estimate {estimate:.3g} B ({parameter}: {what}) vs measured peak {peak:.3g} B, "
        f"ratio {ratio:.2f} outside [0.5, 2]")
