"""The README's promises: its two commands, CI running the same test command, a page read in two minutes,
examples that run, generated blocks (in the README and the docs) that are what their commands print."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tabular_fdiv_cli.readme import SECTIONS, block, check_readme, documents

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    return text, block


def test_readme_opens_with_exactly_two_commands():
    text, block = _readme_commands()
    assert text.index("```bash") < 40  # right under the title
    assert block == ["pip install . && fdiv reproduce",
                     "pip install '.[test,mujoco]' && python -m pytest"]


def test_readme_is_read_in_two_minutes():
    """At most about 200 lines: what it is, the two commands, five commands with their output, the claims in
    one line each, links into the documentation (everything else lives in docs/)."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    commands = re.findall(r"```bash\n(fdiv [^\n]+)\n```", text)
    assert len(commands) == 5
    for cmd in commands:  # each shown command is followed by its generated output
        after = text[text.index(cmd):]
        name = re.search(r"<!-- generated: (\S+) -->", after).group(1)
        assert name in SECTIONS and (SECTIONS[name].command.startswith(cmd)), (cmd, name)
    assert block(text, "claims-compact") is not None


def test_readme_links_resolve():
    text = (ROOT / "README.md").read_text()
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target


def test_ci_runs_the_readmes_test_command():
    _, block = _readme_commands()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert block[1] in ci


def test_gridworld_readings_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "gridworld_readings.py"), "--quick"],
                         capture_output=True, text=True, check=True).stdout
    rows = [line for line in out.splitlines() if line.startswith("| centre") or line.startswith("| corner")]
    assert len(rows) == 2
    assert "right" in rows[1].split("|")[6] and "up" in rows[1].split("|")[7]


def test_enumerate_benchmark_runs():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "enumerate.py"), "--repeat", "1",
                          "--loop-policies", "50", "--json"], capture_output=True, text=True, check=True).stdout
    assert '"speedup_vs_loop_api"' in out


@pytest.mark.slow  # minutes: it times every benchmark once (run with -m slow)
def test_benchmark_runner_runs():
    import json
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--json"],
                         capture_output=True, text=True, check=True).stdout
    doc = json.loads(out)
    assert set(doc) >= {"machine", "enumerate", "dp_vs_enumeration", "dp_10x10_T100", "optimum_vs_enumeration",
                        "optimum_30x30_T100", "check", "estimate", "h3"}
    assert doc["dp_vs_enumeration"]["max_rel_diff"] < 1e-10 and doc["optimum_vs_enumeration"]["agree"]


def test_h2_table_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "h2_table.py"), "--quick"],
                         capture_output=True, text=True, check=True).stdout
    assert out.startswith("Seeds 0, 1, 2; N = 1000")
    assert "| gridworld | V | 5 | in-sample | preferred | normalised |" in out
    assert "Verdict: **" in out


def test_h3_table_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "h3_table.py"), "--quick"],
                         capture_output=True, text=True, check=True).stdout
    assert "| bandit | abc | exact |" in out and "| gridworld | - | exact |" in out


@pytest.mark.parametrize("name", [n for n, sec in SECTIONS.items() if not sec.slow])
def test_generated_readme_block_is_what_its_command_prints(name):
    """Every generated table in the README equals what its command prints now (python -m
    tabular_fdiv_cli.readme --write NAME regenerates it)."""
    for module in SECTIONS[name].requires:
        pytest.importorskip(module, reason=f"block {name} needs an optional extra ({module})")
    assert check_readme([name]) == {}


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, sec in SECTIONS.items() if sec.slow])
def test_generated_readme_block_slow(name):
    for module in SECTIONS[name].requires:
        pytest.importorskip(module, reason=f"block {name} needs an optional extra ({module})")
    assert check_readme([name]) == {}


def test_readme_check_sees_a_stale_block():
    path = next(p for p in documents() if block(p.read_text(), "switch-points") is not None)
    text = path.read_text()
    stale = text.replace("| kl | A · 0.208806 · M", "| kl | A · 0.208807 · M", 1)
    assert stale != text
    assert "switch-points" in check_readme(["switch-points"], text=stale)
    assert "switch-points" in check_readme(["switch-points"], text="no blocks here")


def test_every_generated_block_has_a_home_and_every_marker_a_section():
    names = set()
    for p in documents():
        names |= set(re.findall(r"<!-- generated: (\S+) -->", p.read_text()))
    assert names == set(SECTIONS), (sorted(names - set(SECTIONS)), sorted(set(SECTIONS) - names))


#: Numbers of three or more decimals that README prose may carry outside a generated block: each is a
#: setting, or a result a named test recomputes and compares with the README's own words.
QUOTED = {
    "0.999": "a setting: dagger_search scans the wobble over (0, 0.999)",
    "0.328": "test_readings.py::test_dre_bound_is_flagged_on_the_readme_example",
    "0.180": "test_readings.py::test_dre_bound_is_flagged_on_the_readme_example",
    "0.823": "test_readings.py::test_dre_bound_is_flagged_on_the_readme_example",
}


def test_prose_numbers_come_from_generated_blocks():
    """A result in the prose of the README or a documentation page is a copy of a generated block's (so it is
    stale when the block is), or a quote a test checks; timings (the benchmarks page, code blocks) are exempt."""
    texts = [p.read_text() for p in documents() if p.name != "benchmarks.md"]
    marked = r"<!-- generated: (\S+) -->\n(?:(.*?)\n)?<!-- end generated: \1 -->"
    blocks = "\n".join(m.group(2) or "" for t in texts for m in re.finditer(marked, t, re.S))
    prose = "\n".join(re.sub(r"^```.*?^```", "", re.sub(marked, "", t, flags=re.S), flags=re.S | re.M)
                       for t in texts)
    stray = sorted({m.group(0) for m in re.finditer(r"(?<![\w.])\d+\.\d{3,}", prose)} - set(QUOTED)
                   - {x for x in re.findall(r"\d+\.\d{3,}", blocks)})
    assert not stray, f"numbers in README or docs prose that no generated block prints: {stray}"
    assert not [x for x in QUOTED if x not in prose]  # no stale exemption
