"""benchmarks/kernel.py (issue 26): a quick run records every row with its goal, renders it, never replaces a run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "kernel.py"


def test_quick_run_records_and_renders(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    shown = subprocess.run([sys.executable, str(SCRIPT), "--rows", "dense,sparse", "--quick", "--repeat", "1",
                            "--json", str(out)], capture_output=True, text=True, check=True).stdout
    doc = json.loads(out.read_text())
    assert {"date", "machine", "cores", "load_average", "blas", "repeat", "rows"} <= set(doc)
    works = [r["work"] for r in doc["rows"]]
    assert any("dense S = 100," in w for w in works) and any("sparse S = 1,000" in w for w in works)
    for r in doc["rows"]:
        assert r["ratio"] is not None and r["ratio"] > 0 and r["goal"] > 0 and "best of" in r["note"], r
    batched = next(r for r in doc["rows"] if "batched" in r["work"])
    assert batched["goal"] == 1.5
    again = subprocess.run([sys.executable, str(SCRIPT), "--from-json", str(out)], capture_output=True, text=True,
                           check=True).stdout
    assert again == shown  # the recorded run renders to the table the run printed
    for r in doc["rows"]:
        assert f"| {r['work']} | {r['ratio']:.2f}x" in again


def test_a_recorded_run_is_never_replaced(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    out.write_text("{}")
    done = subprocess.run([sys.executable, str(SCRIPT), "--rows", "dense", "--quick", "--json", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "exists" in done.stderr and out.read_text() == "{}"


def test_short_rows_say_when_they_lose() -> None:
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import kernel
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    doc = {"date": "d", "machine": "m", "cores": 2, "load_average": [1.0, 1.0], "python": "3", "numpy": "2",
           "scipy": "1", "blas": "b", "repeat": 5,
           "rows": [{"work": "a", "ratio": 0.9, "goal": 1.0, "note": ""},
                    {"work": "b", "ratio": 1.2, "goal": 1.5, "note": ""},
                    {"work": "c", "ratio": 0.5, "goal": 1 / 1.3, "note": ""},
                    {"work": "d", "ratio": 1.6, "goal": 1.5, "note": ""}]}
    text = kernel.render(doc)
    assert "| a | 0.90x **loses** |" in text and "| b | 1.20x **short of the goal (1.50x)** |" in text
    assert "| c | 0.50x **short of the goal (0.77x)** |" in text and "| d | 1.60x ✔ |" in text
