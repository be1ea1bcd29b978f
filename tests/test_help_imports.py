"""``fdiv --help`` and every problem command's ``--help`` load typer and the CLI's declarations only (issue 26).

Each check runs the CLI in a fresh interpreter (``python -c``) and reads ``sys.modules`` afterwards: no numpy,
no scipy, and of the library only the modules that declare options (the settings records, their registry, the
noise models' names, the input parsers), never the kernels.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: Top-level modules a help screen must not load.
HEAVY = ("numpy", "scipy", "cvxpy", "matplotlib", "torch", "gymnasium", "pydantic")
#: Library modules a help screen may load: the declarations (settings records, registries, parsers, errors).
DECLARATIONS = {"tabular_fdiv", "tabular_fdiv._version", "tabular_fdiv.errors", "tabular_fdiv.inputs",
                "tabular_fdiv.noise", "tabular_fdiv.registry", "tabular_fdiv.resources", "tabular_fdiv.problems",
                "tabular_fdiv.problems.record", "tabular_fdiv.problems.registry", "tabular_fdiv.problems.bandit",
                "tabular_fdiv.problems.gridworld", "tabular_fdiv.problems.files", "tabular_fdiv.problems.toytext",
                "tabular_fdiv.problems.random_mdps"}

PROBLEM_COMMANDS = ("enumerate", "optimize", "estimate", "landscape", "train", "h3", "sweep", "occupancy",
                    "divergence", "export")


def loaded_by(*argv: str) -> tuple[dict[str, list[str]], str, int]:
    """(heavy top-level modules and library modules loaded by ``fdiv ARGV...``, its stdout, its exit status)."""
    code = ("import json, sys\n"
            "from tabular_fdiv_cli.app import main\n"
            f"sys.argv = ['fdiv', *{list(argv)!r}]\n"
            "status = 0\n"
            "try:\n    main()\nexcept SystemExit as e:\n    status = e.code or 0\n"
            f"heavy = sorted(m for m in {HEAVY!r} if m in sys.modules)\n"
            "lib = sorted(m for m in sys.modules if m.split('.')[0] == 'tabular_fdiv')\n"
            "print('MODULES=' + json.dumps({'heavy': heavy, 'lib': lib, 'status': status}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    head, _, tail = out.rpartition("MODULES=")
    got = json.loads(tail)
    return {"heavy": got["heavy"], "lib": got["lib"]}, head, got["status"]


@pytest.mark.parametrize("argv", [("--help",), ("enumerate", "--help"), ("sweep", "--help")])
def test_help_loads_no_numpy_no_scipy_no_kernels(argv: tuple[str, ...]) -> None:
    mods, text, status = loaded_by(*argv)
    assert status == 0
    assert mods["heavy"] == [], f"fdiv {' '.join(argv)} imported {mods['heavy']}"
    extra = sorted(set(mods["lib"]) - DECLARATIONS)
    assert extra == [], f"fdiv {' '.join(argv)} imported library modules beyond the declarations: {extra}"
    assert "Usage: fdiv" in text


def test_every_problem_command_help_is_light_and_complete() -> None:
    """One interpreter per command would take seconds: each command's help in one process, modules read after."""
    code = ("import json, sys, io, contextlib\n"
            "from tabular_fdiv_cli.app import main\n"
            "texts = {}\n"
            f"for name in {list(PROBLEM_COMMANDS)!r}:\n"
            "    sys.argv = ['fdiv', name, '--help']\n"
            "    buf = io.StringIO()\n"
            "    with contextlib.redirect_stdout(buf):\n"
            "        try:\n            main()\n        except SystemExit:\n            pass\n"
            "    texts[name] = buf.getvalue()\n"
            f"heavy = sorted(m for m in {HEAVY!r} if m in sys.modules)\n"
            "print(json.dumps({'heavy': heavy, 'texts': texts}))\n")
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout)
    assert out["heavy"] == []
    for name, text in out["texts"].items():
        assert f"Usage: fdiv {name}" in text, name
        for flag in ("--env", "--mdp", "--noise"):
            assert flag in text, (name, flag)
    assert "uniform_other" in " ".join(out["texts"]["enumerate"].split())  # the noise models' names, read lazily


def test_declared_divergence_names_are_the_registry_rows() -> None:
    from tabular_fdiv.divergences import NAMES
    from tabular_fdiv_cli.app import DIVERGENCE_NAMES

    assert DIVERGENCE_NAMES == NAMES


def test_help_still_names_every_divergence() -> None:
    from tabular_fdiv_cli.app import DIVERGENCE_NAMES

    _, text, _ = loaded_by("enumerate", "--help")
    flat = "".join(text.split())
    for name in DIVERGENCE_NAMES:
        assert name in flat, name


def test_noise_models_are_policy_s_names() -> None:
    """:mod:`tabular_fdiv.noise` is the one registry; :mod:`tabular_fdiv.policy` re-exports it."""
    from tabular_fdiv import noise, policy

    assert policy.NOISE_MODELS is noise.NOISE_MODELS and policy.get_noise is noise.get_noise
    assert policy.NoiseModel is noise.NoiseModel
