"""Shared fixtures: one seeded generator per test, and the hypothesis profile; one BLAS thread per xdist worker."""

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # The default run has one worker per core (pyproject's addopts, -n auto): a worker's BLAS and OpenMP pools
    # of the machine's cores would oversubscribe them, and OpenBLAS's spinning threads then stall each other
    # (the default run took 19 min on two cores this way, 9.5 min in one process).  One thread a worker, set
    # before numpy loads; the commands' subprocesses inherit it.
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile("default", max_examples=60, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
# CI (CI=true) draws the same examples every run, so that a landing never hinges on a new random draw;
# local runs keep exploring new ones (and a failure they find is pinned with @example).
settings.register_profile("ci", parent=settings.get_profile("default"), derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") == "true" else "default")


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator seeded once per test: same seed, same draws."""
    return np.random.default_rng(20201213)


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory):
    """One ``fdiv reproduce --quick --json`` (with the committed MuJoCo runs) shared by the tests that read it.

    Returns ``(doc, out)``: the JSON document and the output folder.  It takes minutes, so the suite
    runs it once, not once per test: under xdist the first worker to ask runs it into the run's shared
    base folder (a file lock held meanwhile) and the others read its document (the tests only read it).
    """
    import json
    from pathlib import Path

    from filelock import FileLock
    from typer.testing import CliRunner

    from tabular_fdiv_cli import app

    base = tmp_path_factory.getbasetemp()
    shared = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "quick-reproduction"
    with FileLock(f"{shared}.lock"):
        out, doc_file = shared / "figs", shared / "doc.json"
        if not doc_file.is_file():
            shared.mkdir(exist_ok=True)
            runs = Path(__file__).resolve().parents[1] / "results" / "mujoco" / "main"
            res = CliRunner().invoke(app, ["reproduce", "--quick", "--out", str(out), "--json", "--mujoco-runs",
                                           str(runs)])
            assert res.exit_code == 0, res.stderr
            doc_file.write_text(res.stdout)
        return json.loads(doc_file.read_text()), out
