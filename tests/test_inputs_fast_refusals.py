"""Bad input is refused before the heavy work and imports (issue 23, found by a battery: ``fdiv estimate``
refusals took about 1.5 s of CPU, most of it importing the H2 experiment and scipy.optimize).

Each case runs ``fdiv`` in a fresh interpreter (what a user runs) and reads ``sys.modules`` at the refusal:
an estimate option that is wrong is refused before :mod:`tabular_fdiv.paper.h2` (and with it
``scipy.optimize``) is imported and before the problem's class is evaluated.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

PROBE = """
import json, resource, sys
from tabular_fdiv_cli.app import app
try:
    app(sys.argv[1:])
except SystemExit as e:
    code = e.code
cpu = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"code": code, "cpu": cpu.ru_utime + cpu.ru_stime,
                  "loaded": [m for m in ("tabular_fdiv.paper.h2", "scipy.optimize", "numpy") if m in sys.modules]}))
"""


def _probe(args: list[str]) -> tuple[dict, str]:
    done = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, timeout=60)
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


@pytest.mark.parametrize("bad", [["--samples", "0"], ["--max-policies", "0"], ["--mode", "nope"],
                                 ["--estimator", "nope"], ["--divergence", "kl,kl"], ["--env", "nope"]])
def test_estimate_refuses_before_the_experiment_loads(bad: list[str]) -> None:
    args = ["estimate", "--env", "bandit", "--samples", "10", "--repeats", "1"]
    for flag in bad[::2]:
        if flag in args:
            i = args.index(flag)
            del args[i:i + 2]
    out, err = _probe(args + bad)
    assert out["code"] == 2 and err.startswith("error: ") and err.count("\n") == 1, (bad, out, err)
    field = bad[0].lstrip("-").replace("-", "_")
    assert err.startswith(f"error: {field}:") or err.startswith(f"error: {bad[0].lstrip('-')}:"), err
    assert not {"tabular_fdiv.paper.h2", "scipy.optimize"} & set(out["loaded"]), f"{bad}: refused after {out['loaded']}"
    print(f"{bad}: {out['cpu']:.2f} s of CPU")
    assert out["cpu"] < 2.0, f"{bad}: {out['cpu']:.2f} s of CPU"


@pytest.mark.parametrize("command", ["enumerate", "estimate", "optimize"])
def test_an_mdp_that_is_not_a_regular_file_is_refused_before_the_library_loads(tmp_path, command: str) -> None:
    """A FIFO (which would block an open forever) as --mdp: refused before numpy is imported (a fresh
    ``fdiv`` then answers in about 0.15 s of CPU)."""
    import os

    os.mkfifo(tmp_path / "pipe")
    extra = ["--divergence", "kl"] if command == "optimize" else []
    out, err = _probe([command, *extra, "--mdp", str(tmp_path / "pipe")])
    assert out["code"] == 2 and err.startswith("error: mdp: is a FIFO (named pipe)"), (out, err)
    assert out["loaded"] == [], f"refused after importing {out['loaded']}"
    print(f"{command}: {out['cpu']:.2f} s of CPU")
    assert out["cpu"] < 1.0, f"{out['cpu']:.2f} s of CPU"
