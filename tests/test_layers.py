"""The house by role: every import of every module (function-level ones too) points down the layers.

Layers, lowest first: the exact core (``mdp``, ``policy``, ``occupancy``,
``trajectory``, ``parametric``, ``divergences``, ...), ``problems``, then
``analysis`` and ``mujoco``, then ``paper``, then the CLI
(``tabular_fdiv_cli``).  A module may import its own layer and those below it,
never one above: nothing in the library imports ``paper`` or the CLI, and
``paper`` never imports the CLI.  The package's ``__init__`` is the public
face of the core and the problems, so it ranks with ``problems``.
"""

import ast
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Rank of each layer: an import may only go to a rank <= the importer's.
RANKS = {"core": 0, "problems": 1, "analysis": 2, "mujoco": 2, "paper": 3, "cli": 4}
#: The library's folders and their layers (``divergences/`` is the core's registry of f-divergences).
FOLDERS = {"divergences": "core", "problems": "problems", "analysis": "analysis", "mujoco": "mujoco", "paper": "paper"}
#: Folders that are part of the core (rank 0): the divergence registry package.
CORE_FOLDERS = ("divergences",)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[0] == "cli":
        parts[0] = "tabular_fdiv_cli"
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer(module: str) -> str | None:
    """The layer of a project module (``None`` outside the project)."""
    parts = module.split(":")[0].split(".")
    if parts[0] == "tabular_fdiv_cli" or parts == ["tabular_fdiv", "__main__"]:  # python -m tabular_fdiv runs the CLI
        return "cli"
    if parts[0] != "tabular_fdiv":
        return None
    if parts == ["tabular_fdiv"]:
        return "problems"
    return FOLDERS.get(parts[1], "core")


def _is_module(name: str) -> bool:
    """Whether ``name`` is an importable module, or ``pkg:attr`` an attribute that ``pkg`` defines."""
    if ":" in name:
        module, attr = name.split(":")
        return _is_module(module) and hasattr(importlib.import_module(module), attr)
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def imports(text: str, me: str, is_package: bool = False):
    """Every import in a module's source, resolved to absolute names: ``(module, line)``.

    ``from pkg import name`` also yields ``pkg.name`` where that is a module.
    """
    package = me if is_package else me.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield module, node.lineno
            for a in node.names:
                if layer(module) and a.name != "*":
                    sub = f"{module}.{a.name}"
                    yield (sub if _is_module(sub) else f"{module}:{a.name}"), node.lineno


def violations(text: str, me: str, is_package: bool = False) -> list[str]:
    """The imports of one module that run up the layers or name no module."""
    mine, bad = layer(me), []
    for module, line in imports(text, me, is_package):
        theirs = layer(module)
        if theirs is None:
            continue
        if not _is_module(module):
            bad.append(f"line {line}: {module} does not exist")
        elif RANKS[theirs] > RANKS[mine]:
            bad.append(f"line {line}: {me} ({mine}) imports {module} ({theirs})")
    return bad


MODULES = sorted([*(ROOT / "tabular_fdiv").rglob("*.py"), *(ROOT / "cli").rglob("*.py")])


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(ROOT)) for p in MODULES])
def test_every_import_points_down_the_layers(path):
    assert violations(path.read_text(), module_name(path), path.name == "__init__.py") == []


def test_every_library_folder_has_a_layer():
    """A new folder under tabular_fdiv/ must be given a rank here before it can hold code."""
    folders = {p.parent.name for p in (ROOT / "tabular_fdiv").glob("*/__init__.py")}
    assert folders <= set(FOLDERS) | set(CORE_FOLDERS), folders - set(FOLDERS) - set(CORE_FOLDERS)


def test_the_rule_catches_upward_and_dangling_imports():
    """The checker itself, on made-up sources: function-level and relative imports count."""
    assert violations("def f():\n    from .paper import h1\n", "tabular_fdiv.mdp")
    assert violations("from ..analysis.check import CLAIMS\n", "tabular_fdiv.problems.files")
    assert violations("import tabular_fdiv_cli.render\n", "tabular_fdiv.paper.readings")
    assert violations("from .. import paper\n", "tabular_fdiv.analysis.evaluate")
    assert violations("from .nowhere import x\n", "tabular_fdiv.mdp")
    assert violations("def f():\n    from . import certify\n", "tabular_fdiv_cli.reports")
    assert violations("from .mdp import NoSuchName\n", "tabular_fdiv.occupancy")
    assert not violations("from ..occupancy import state_per_time\n", "tabular_fdiv.paper.h1")
    assert not violations("from tabular_fdiv.paper import h1\n", "tabular_fdiv_cli.reports")
