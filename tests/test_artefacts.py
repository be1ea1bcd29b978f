"""Artefacts that reproduce: the same figure bytes from two processes, last-bit noise in the data absorbed,
no dates or library versions in the files, and ``fdiv reproduce`` writing no tracked file by default."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tabular_fdiv.paper import figures as F
from tabular_fdiv.paper.reproduce import FULL_OUT, QUICK_OUT, default_out

ROOT = Path(__file__).resolve().parents[1]

#: Draws the H2 figure (the one whose PDF differed between machines) from a seeded experiment and prints the
#: sha256 of its PNG, PDF and SVG bytes as one JSON line.
_DRAW = """
import hashlib, json
from tabular_fdiv import bandit
from tabular_fdiv.paper import figures as F
from tabular_fdiv.paper.h2 import h2_experiment
res = h2_experiment(bandit(), samples=200, repeats=5, seed=0)
out = {}
for fmt in ("png", "pdf", "svg"):
    fig = F.h2_figure(res.true, {k: res.mean(k) for k in res.divergences}, res.preferred)
    out[fmt] = hashlib.sha256(F.figure_bytes(fig, fmt)).hexdigest()
print(json.dumps(out))
"""


def _draw(env: dict[str, str]) -> dict[str, str]:
    done = subprocess.run([sys.executable, "-c", _DRAW], capture_output=True, text=True, check=True,
                          env={**os.environ, **env}, cwd=ROOT)
    return json.loads(done.stdout)


def test_a_figure_is_byte_identical_from_two_processes():
    """Two interpreters with different hash seeds, BLAS thread counts and a SOURCE_DATE_EPOCH in one: the same
    bytes in every format."""
    a = _draw({"PYTHONHASHSEED": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    b = _draw({"PYTHONHASHSEED": "2", "OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2",
               "SOURCE_DATE_EPOCH": "1700000000"})
    assert a == b and set(a) == {"png", "pdf", "svg"}


def _h2_like(nudge: float):
    """An H2-like figure whose data differ from the base by a relative ``nudge`` (every value, and once more
    one estimate: the figure normalises by the maximum, so a common scale alone would not change it)."""
    rng = np.random.default_rng(0)
    true = {"kl": rng.uniform(0.1, 2.0, 40), "rkl": rng.uniform(0.1, 2.0, 40)}
    est = {k: v * rng.uniform(0.7, 1.1, 40) for k, v in true.items()}
    est["kl"][5] *= 1.0 + nudge
    return F.h2_figure({k: v * (1.0 + nudge) for k, v in true.items()}, est,
                       {"kl": np.array([0, 3]), "rkl": np.array([1])})


@pytest.mark.parametrize("fmt", ["pdf", "png", "svg"])
def test_last_bit_differences_in_the_data_do_not_reach_the_bytes(fmt):
    """What two machines' BLAS do to a result (a relative 1e-9 here) is rounded away before drawing."""
    assert F.figure_bytes(_h2_like(0.0), fmt) == F.figure_bytes(_h2_like(1e-9), fmt)
    assert F.figure_bytes(_h2_like(0.0), fmt) != F.figure_bytes(_h2_like(0.05), fmt)  # the data still counts


def test_files_carry_no_date_and_no_library_version():
    fig = _h2_like(0.0)
    pdf, png, svg = (F.figure_bytes(fig, fmt) for fmt in ("pdf", "png", "svg"))
    import matplotlib

    for data in (pdf, png, svg):
        assert matplotlib.__version__.encode() not in data
    assert b"CreationDate" not in pdf and b"tabular-fdiv" in pdf
    assert b"tabular-fdiv" in png and b"<dc:date>" not in svg


def test_quantise_rounds_to_the_declared_digits_and_keeps_infinities():
    x = np.array([1.23456789, -0.000000001, np.inf, 0.0])
    r = F._round(x)
    assert r[0] == pytest.approx(1.234568, abs=1e-15) and r[1] == 0.0 and np.signbit(r[1]) == False  # noqa: E712
    assert np.isinf(r[2]) and r[3] == 0.0
    assert abs(F._round(np.array([123456.789]))[0] - 123456.789) <= 10.0 ** (5 - F.SIGNIFICANT) / 2 + 1e-9


def _tracked(path: str) -> bool:
    done = subprocess.run(["git", "ls-files", "--error-unmatch", path], cwd=ROOT, capture_output=True)
    return done.returncode == 0


def test_reproduce_writes_no_tracked_folder_by_default():
    """The README's first command leaves ``git status`` clean: the default output folders are ignored by git and
    hold no tracked file (the committed figures are rewritten only with ``--out figures``)."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    for quick in (False, True):
        out = default_out(quick)
        assert out in (FULL_OUT, QUICK_OUT) and not out.startswith("figures")
        ignored = subprocess.run(["git", "check-ignore", "-q", f"{out}/report.html"], cwd=ROOT)
        assert ignored.returncode == 0, f"{out}/ is not ignored by git"
        listed = subprocess.run(["git", "ls-files", out], cwd=ROOT, capture_output=True, text=True).stdout
        assert listed == ""
    assert _tracked("figures/h2-true-vs-estimated.pdf")

