"""Resource guards: work that cannot fit is refused from its inputs, fast, before anything is allocated."""

import time

import pytest
from typer.testing import CliRunner

from tabular_fdiv import FdivError, gridworld
from tabular_fdiv.occupancy import state_per_time
from tabular_fdiv.resources import format_size, limited_memory, memory_limit, parse_size, require
from tabular_fdiv_cli import app

runner = CliRunner()

#: One input per command that would need far more than 100 GiB.
HUGE = [
    ("enumerate", "--env", "gridworld", "--rows", "4096", "--cols", "4096"),  # the sparse grid itself
    ("sweep", "--env", "gridworld", "--rows", "4096", "--cols", "4096"),
    ("optimize", "--env", "gridworld", "--rows", "300", "--cols", "300", "--horizon", "100000", "--divergence", "rkl",
     "--time-indexed", "--level", "trajectory"),
    ("optimize", "--env", "gridworld", "--rows", "30", "--cols", "30", "--horizon", "100000", "--divergence", "tv"),
    ("occupancy", "--env", "gridworld", "--rows", "40", "--cols", "40", "--horizon", "1000000"),
    ("divergence", "--env", "gridworld", "--horizon", "1000", "--learner", "uniform", "--mc-samples", "100000000000",
     "--trajectory-limit", "10"),
    ("landscape", "--env", "gridworld", "--horizon", "1000000", "--points", "100000"),
    ("train", "--env", "gridworld", "--algo", "bc", "--iterations", "10000000000"),
    ("train", "--env", "gridworld", "--algo", "rkl-vim", "--samples", "1000000000000", "--iterations", "2"),
    ("h3", "--env", "gridworld", "--seeds", "1000000000"),
    ("estimate", "--env", "gridworld", "--samples", "1000000000000"),
    ("estimate", "--env", "bandit", "--samples", "1000000", "--repeats", "100000000"),
    ("export", "--env", "gridworld", "--rows", "4096", "--cols", "4096", "--out", "never.json"),
]


@pytest.mark.parametrize("args", HUGE, ids=[" ".join(a[:3]) + ("..." if len(a) > 3 else "") for a in HUGE])
def test_work_that_cannot_fit_is_refused_fast(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    t0 = time.process_time()  # this process's CPU (the command runs in it): a busy machine's wait is not work
    res = runner.invoke(app, list(args))
    took = time.process_time() - t0
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == 2 and len(lines) == 1, (res.exit_code, res.stderr[-500:])
    assert lines[0].startswith("error: ") and "would need about" in lines[0] and "memory limit" in lines[0]
    assert took < 2.0
    assert not list(tmp_path.iterdir())


def test_max_memory_lowers_the_limit_and_resets():
    res = runner.invoke(app, ["--max-memory", "100B", "occupancy", "--env", "bandit"])
    assert res.exit_code == 2 and "over the memory limit 100 B" in res.stderr
    assert runner.invoke(app, ["occupancy", "--env", "bandit"]).exit_code == 0  # back to the default
    res = runner.invoke(app, ["--max-memory", "lots", "occupancy", "--env", "bandit"])
    assert res.exit_code == 2 and res.stderr.startswith("error: max-memory: must be a size such as 8GiB")


def test_sizes_parse_and_format():
    assert parse_size("8GiB") == 8 * 2**30 and parse_size("500MB") == 500_000_000 and parse_size("2e9") == 2 * 10**9
    assert parse_size(" 1.5 kib ") == 1536
    for bad in ("", "x", "-1GB", "0", "1 parsec", "nan"):
        with pytest.raises(FdivError, match="max-memory"):
            parse_size(bad)
    assert format_size(966 * 2**30) == "966 GiB" and format_size(512) == "512 B"


def test_require_names_the_parameter_and_the_estimate():
    with limited_memory(2**20):
        assert memory_limit() == 2**20
        require("points", 2**20, "exactly the limit")  # fits
        with pytest.raises(FdivError, match=r"^points: the grid would need about 2 MiB, over the memory limit 1 MiB"):
            require("points", 2**21, "the grid")
        with pytest.raises(FdivError, match="horizon"):
            state_per_time(gridworld(horizon=100_000).mdp, gridworld().expert)
    assert memory_limit() > 2**20
