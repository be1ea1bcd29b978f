"""The habits of a maintained package: one version, ``fdiv --version``, ``python -m tabular_fdiv``, ``py.typed``,
the files a newcomer looks for, every test dependency declared in the extra that needs it, extra hints that
work from a checkout too."""

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

import tabular_fdiv
from tabular_fdiv._version import __version__
from tabular_fdiv_cli import app

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_one_version_source():
    assert PYPROJECT["project"]["dynamic"] == ["version"] and "version" not in PYPROJECT["project"]
    assert PYPROJECT["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "tabular_fdiv._version.__version__"}
    assert tabular_fdiv.__version__ == __version__
    cff = (ROOT / "CITATION.cff").read_text()
    assert f"\nversion: {__version__}\n" in cff


def test_fdiv_version():
    out = CliRunner().invoke(app, ["--version"])
    assert out.exit_code == 0 and out.output == f"fdiv (tabular-fdiv) {__version__}\n"


def test_python_dash_m_runs_the_cli():
    done = subprocess.run([sys.executable, "-m", "tabular_fdiv", "--version"], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == f"fdiv (tabular-fdiv) {__version__}"
    done = subprocess.run([sys.executable, "-m", "tabular_fdiv", "enumerate", "--env", "nowhere"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.startswith("error: ") and "Traceback" not in done.stderr


def test_py_typed_ships():
    assert (ROOT / "tabular_fdiv" / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["tabular_fdiv"]


def test_the_files_a_newcomer_looks_for():
    lic = (ROOT / "LICENSE").read_text()
    assert lic.startswith("MIT License") and PYPROJECT["project"]["license"] == "MIT"
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in cff and "Imitation Learning as f-Divergence Minimization" in cff
    assert "preferred-citation:" in cff and "family-names: Srinivasa" in cff
    log = (ROOT / "CHANGELOG.md").read_text()
    assert log.startswith("# Changelog") and f"## [{__version__}]" in log


#: The distribution that provides each third-party module the tests import.
DISTRIBUTIONS = {"numpy": "numpy", "scipy": "scipy", "cvxpy": "cvxpy", "matplotlib": "matplotlib", "typer": "typer",
                 "rich": "rich", "threadpoolctl": "threadpoolctl", "pytest": "pytest", "hypothesis": "hypothesis",
                 "mpmath": "mpmath"}


def _module_level_imports(path: Path) -> set[str]:
    """Top-level names imported when pytest collects ``path`` (imports inside functions or ``try`` are not)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level:
            names.add(node.module.split(".")[0])
    return names


def _declared(extra: str) -> set[str]:
    deps = PYPROJECT["project"]["dependencies"] + PYPROJECT["project"]["optional-dependencies"][extra]
    return {d.split(">")[0].split("=")[0].split("[")[0].split("<")[0].strip().lower() for d in deps}


@pytest.mark.parametrize("path", sorted((ROOT / "tests").glob("*.py")), ids=lambda p: p.name)
def test_every_module_level_test_import_is_declared_in_the_test_extra(path):
    """``pip install '.[test]'`` then ``python -m pytest`` collects every test file (the MuJoCo ones skip):
    what a test file imports at collection is the core's dependencies or the test extra's."""
    local = {"tabular_fdiv", "tabular_fdiv_cli"} | {p.stem for p in (ROOT / "tests").glob("*.py")}  # sibling tests
    third = {n for n in _module_level_imports(path) if n not in sys.stdlib_module_names and n not in local}
    unknown = third - set(DISTRIBUTIONS)
    assert not unknown, f"{path.name} imports {sorted(unknown)} at module level: declare it, or import it lazily"
    missing = {DISTRIBUTIONS[n] for n in third} - _declared("test")
    assert not missing, f"{path.name} needs {sorted(missing)}, not in the core or the test extra"


def test_missing_extra_hints_name_both_install_forms():
    """A hint helps from PyPI (``tabular-fdiv[gym]``) and from a checkout (``'.[gym]'``)."""
    for rel, extra in (("tabular_fdiv/problems/toytext.py", "gym"), ("tabular_fdiv/mujoco/deps.py", "mujoco"),
                       ("tabular_fdiv/mujoco/ray_sweep.py", "mujoco"), ("cli/mujoco.py", "mujoco")):
        text = (ROOT / rel).read_text()
        assert f"pip install 'tabular-fdiv[{extra}]'" in text and f"pip install '.[{extra}]'" in text, rel
    from tabular_fdiv.problems import toytext

    assert "pip install 'tabular-fdiv[gym]'" in toytext._GYM_MISSING and "'.[gym]'" in toytext._GYM_MISSING


@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory):
    """The wheel built from this checkout, unpacked with ``pip install --no-deps --target`` (the dependencies are
    this interpreter's: no network).  Where no wheel can be built the tests skip, except in CI (CI=true), whose
    environment has the build backend (.ci/run installs it)."""
    import os

    out = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-v", "-w",
                            str(out / "dist"), str(ROOT)], capture_output=True, text=True)
    (out / "build.log").write_text(build.stdout + build.stderr)  # -v: the backend's warnings are in it
    if build.returncode != 0:
        why = f"cannot build a wheel here: {build.stderr.strip().splitlines()[-1:]}"
        if os.environ.get("CI") == "true":
            pytest.fail(why)
        pytest.skip(why)
    wheel = next((out / "dist").glob("tabular_fdiv-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(out / "site"),
                    str(wheel)], check=True, capture_output=True)
    return wheel, out / "site"


def test_the_wheel_builds_without_backend_warnings(wheel_site):
    """setuptools' deprecations (a license table, data folders named like packages but not declared) are
    warnings today and errors on a later setuptools: the build log has none."""
    wheel, _ = wheel_site
    log = (wheel.parents[1] / "build.log").read_text()
    warned = sorted({line.strip() for line in log.splitlines() if "BuildBackendWarning" in line})
    assert not warned, warned


def _from_wheel(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    import os

    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=cwd, env=env)


def test_the_wheel_ships_py_typed_and_the_version(wheel_site):
    import zipfile

    wheel, _ = wheel_site
    names = zipfile.ZipFile(wheel).namelist()
    assert "tabular_fdiv/py.typed" in names and "tabular_fdiv/_version.py" in names
    assert f"tabular_fdiv-{__version__}-" in wheel.name


def test_the_installed_wheel_runs_outside_the_checkout(wheel_site, tmp_path):
    """From another folder, the wheel's package (not the checkout's) answers: version, an exact command."""
    _, site = wheel_site
    where = _from_wheel(site, "-c", "import tabular_fdiv; print(tabular_fdiv.__file__)", cwd=tmp_path)
    assert where.returncode == 0 and where.stdout.strip().startswith(str(site)), where
    done = _from_wheel(site, "-m", "tabular_fdiv", "--version", cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.strip() == f"fdiv (tabular-fdiv) {__version__}"
    done = _from_wheel(site, "-m", "tabular_fdiv", "enumerate", "--env", "bandit", "--eps", "0.28", "--json",
                       cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    import json

    doc = json.loads(done.stdout)
    assert doc["env"] == "bandit"


def test_the_readme_check_from_the_wheel_is_one_line(wheel_site, tmp_path):
    """Installed from a wheel and run outside a checkout there is no README to check: one line, exit 2."""
    _, site = wheel_site
    done = _from_wheel(site, "-m", "tabular_fdiv_cli.readme", "--check", cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.startswith("error: readme: no tabular-fdiv checkout here or above")
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1


def _checkout_mujoco_rows() -> dict[str, dict]:
    """The MuJoCo claims' rows from the checkout's committed logs (``results/mujoco/main`` and its siblings: what
    the wheel ships as package data and ``fdiv reproduce`` reads by default)."""
    from tabular_fdiv.mujoco.runlogs import find_runs
    from tabular_fdiv.paper.claims import StudyContext, claim_row, registered

    root = ROOT / "results" / "mujoco" / "main"
    ctx = StudyContext({"mujoco_root": root, "mujoco_runs": find_runs(root), "settings": {}})
    return {c.id: claim_row(c, ctx, {}) for c in registered() if c.id.startswith("mujoco")}


@pytest.mark.slow  # minutes: the whole quick reproduction, from the wheel (.ci/run runs it: -m slow)
def test_the_installed_wheel_reproduces_quick_outside_the_checkout(wheel_site, tmp_path):
    """``fdiv reproduce --quick`` from the wheel, in an empty folder: the figures and report.html land in that
    folder's ``reproduction/quick/``, every claim has its row, and the MuJoCo claims read the logs that ship
    in the wheel (the same rows as the checkout's committed logs give; not "not run")."""
    import json

    from tabular_fdiv.paper.claims import registered

    _, site = wheel_site
    done = _from_wheel(site, "-m", "tabular_fdiv", "reproduce", "--quick", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    doc = json.loads(done.stdout)
    out = (tmp_path / "reproduction" / "quick").resolve()
    assert (tmp_path / doc["report_html"]).resolve() == out / "report.html" and (out / "report.html").is_file()
    paths = [(tmp_path / p).resolve() for f in doc["figures"] for p in f["paths"]]  # relative to the run's folder
    assert paths and all(p.parent == out and p.is_file() for p in paths)
    assert [c["id"] for c in doc["claims"]] == [c.id for c in registered()]
    page = (out / "report.html").read_text()
    assert all(c["id"] in page for c in doc["claims"])
    got = {c["id"]: c for c in doc["claims"] if c["id"].startswith("mujoco")}
    want = _checkout_mujoco_rows()
    assert {k: (v["verdict"], v["readings"]) for k, v in got.items()} == \
        {k: (v["verdict"], v["readings"]) for k, v in want.items()}
    read = [k for k, v in got.items() if v["verdict"] != "not run"]
    assert {"mujoco", "mujoco-alpha", "mujoco-sluggish"} <= set(read), {k: v["verdict"] for k, v in got.items()}


def test_ci_gates_on_the_linter_and_the_type_checker():
    """``.ci/run`` (``set -e``) runs ruff over the whole tree and mypy over both packages as plain lines, so one
    finding fails the run, with the tools of the ``lint`` extra; and it runs the slow wheel test."""
    lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert "set -euo pipefail" in lines and "pip install --quiet '.[docs,lint]'" in lines
    assert "ruff check ." in lines and "mypy tabular_fdiv cli" in lines
    assert not [line for line in lines if ("ruff" in line or "mypy" in line) and "||" in line]
    assert "python -m pytest -m slow tests/test_install.py" in lines
    assert {"ruff", "mypy"} <= _declared("lint")
