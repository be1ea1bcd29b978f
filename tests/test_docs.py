"""The documentation site: mkdocs.yml names every page, the pages' links resolve, each tutorial's code runs
when the site is built (markdown-exec: a block that fails fails ``mkdocs build --strict``), quoted error
lines are what the commands print, and ``mkdocs build --strict`` passes where the ``docs`` extra is
installed."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tabular_fdiv_cli.readme import DOCS

ROOT = Path(__file__).resolve().parents[1]


def _nav_pages() -> list[str]:
    text = (ROOT / "mkdocs.yml").read_text()
    return re.findall(r"^\s+- [^\n]*?(\S+\.md)$", text[text.index("\nnav:"):], re.M)


def test_every_nav_page_exists_and_every_page_is_in_the_nav():
    pages = _nav_pages()
    assert "index.md" in pages and "api.md" in pages and len(pages) == len(set(pages))
    for page in pages:
        assert (DOCS / page).is_file(), page
    on_disk = {str(p.relative_to(DOCS)) for p in DOCS.rglob("*.md")}
    # docs/extending.md is the registries' page (its author adds it to the nav)
    assert on_disk - set(pages) <= {"extending.md"}, on_disk - set(pages)


def test_page_links_resolve():
    for page in DOCS.rglob("*.md"):
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            assert (page.parent / target).resolve().exists(), f"{page.relative_to(ROOT)}: {target}"


_EXEC = re.compile(r'^```(console|python) exec="on"[^\n]*\n(.*?)^```', re.S | re.M)


def test_every_tutorial_command_runs_when_the_site_is_built():
    """Each tutorial's commands are blocks that markdown-exec runs during the build (the plugin is in
    mkdocs.yml and in the docs extra), so a tutorial whose command fails fails the build; the one command left
    as plain text is the reproduction's minutes-long first command, whose claims table is a generated block
    (checked by the slow tests)."""
    assert re.search(r"^plugins:\n(?:  - .*\n)*  - markdown-exec$", (ROOT / "mkdocs.yml").read_text(), re.M)
    docs_extra = re.search(r"^docs = \[(.*?)\]$", (ROOT / "pyproject.toml").read_text(), re.S | re.M)
    assert docs_extra and "markdown-exec" in docs_extra[1] and "tabular-fdiv[gym]" in docs_extra[1]
    executed = {}
    for page in sorted((DOCS / "tutorials").glob("*.md")):
        text = page.read_text()
        blocks = _EXEC.findall(text)
        executed[page.stem] = len(blocks)
        for lang, body in blocks:
            if lang == "console":  # one command per block, shown with its prompt
                assert re.fullmatch(r"\$ fdiv [^\n]+\n", body), (page.name, body)
        plain = re.findall(r"^```(?:bash|console|sh)\n(.*?)^```", text, re.S | re.M)
        assert [b for b in plain if "fdiv" in b] == (["pip install . && fdiv reproduce\n"]
                                                     if page.stem == "reproduce" else []), page.name
        assert "<!-- generated: tutorial-" not in text, page.name  # their output is the build's now
    assert executed == {"certify": 2, "frozenlake": 2, "own-mdp": 4, "reproduce": 1}, executed


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("markdown_exec") is None,
                    reason="the docs extra is not installed (pip install '.[docs]')")
def test_a_failing_tutorial_block_fails_the_build(tmp_path):
    """The site's own plugin and hook settings on a one-page site: a command that exits 2 (its error line in the
    build's log) aborts the strict build; the same page with a command that works builds."""
    config = (ROOT / "mkdocs.yml").read_text()
    hooks = re.search(r"^hooks:\n(?:  - .*\n)+", config, re.M)
    assert hooks, "mkdocs.yml: no hooks"
    (tmp_path / "docs").mkdir()
    (tmp_path / "mkdocs.yml").write_text("site_name: t\nstrict: true\n"
                                         + hooks[0].replace("docs/hooks.py", str(DOCS / "hooks.py"))
                                         + "plugins:\n  - markdown-exec\nmarkdown_extensions:\n"
                                           "  - pymdownx.superfences\n")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    for mdp, ok in ((ROOT / "examples" / "no-such.json", False), (ROOT / "examples" / "two_paths.json", True)):
        (tmp_path / "docs" / "index.md").write_text(
            f'# t\n\n```console exec="on" source="above" result="text"\n$ fdiv occupancy --mdp {mdp}\n```\n')
        done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict"], capture_output=True, text=True,
                              cwd=tmp_path, env=env)
        assert (done.returncode == 0) == ok, done.stderr[-2000:]
        if not ok:
            assert "exited with unexpected code 2" in done.stderr and "error: mdp: no such file" in done.stderr
        else:
            assert "rho_t(s)" in (tmp_path / "site" / "index.html").read_text()


def test_the_figures_the_pages_show_are_committed():
    assert (DOCS / "figures").resolve() == (ROOT / "figures").resolve()
    for page in DOCS.rglob("*.md"):
        for target in re.findall(r"\]\((\.\./)*figures/([^)]+)\)", page.read_text()):
            assert (ROOT / "figures" / target[1]).is_file(), target


@pytest.mark.parametrize("args, quote", [
    (["optimize", "--env", "gridworld", "--rows", "300", "--cols", "300", "--divergence", "kl"],
     "error: horizon: a convex program over 6 x 90000 x 4 occupancy entries (6 x 360000 x 90000 flow coefficients) "
     "would need about 70.7 TiB, over the memory limit"),
    (["enumerate", "--env", "gridworld", "--rows", "300", "--cols", "300"],
     "error: policy class: 6.27e+54184 policies exceed the enumeration limit 16,777,216; fdiv optimize finds "
     "optima without enumerating the class"),
])
def test_the_guide_quotes_the_memory_guard_as_it_prints(args, quote):
    guide = " ".join((DOCS / "guide" / "commands.md").read_text().split())
    assert quote in guide
    done = subprocess.run([sys.executable, "-m", "tabular_fdiv", "--max-memory", "20GiB", *args], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 2 and done.stderr.startswith(quote.split(" over the memory limit")[0]), done.stderr


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None,
                    reason="the docs extra is not installed (pip install '.[docs]')")
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          capture_output=True, text=True, cwd=ROOT, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "site" / "index.html").is_file() and (tmp_path / "site" / "api" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    assert "FiniteMDP" in api and "StageClock" in api


def test_every_test_the_guarantees_name_exists():
    """The guarantee section names the test that holds each line: each named test is a real test."""
    text = (DOCS / "guide" / "commands.md").read_text()
    section = text[text.index("## What every command guarantees"):]
    named = set(re.findall(r"`(test_[a-z0-9_]+)(?:_\*)?`", section))
    defined = " ".join(p.read_text() for p in (ROOT / "tests").glob("test_*.py"))
    missing = [n for n in sorted(named) if not re.search(rf"def {n}", defined)]
    assert len(named) >= 15 and missing == [], missing
