"""Terminal tables fit 80 columns (issue 27, item 6); the full text stays in --json and --markdown."""

from __future__ import annotations

import io
from typing import Any

from rich.console import Console

from tabular_fdiv_cli import render

WIDTH = 80

LONG = ("the learner's average state-action distribution under reverse KL collapses onto the mode the expert visits "
        "most, while forward KL covers both modes and the Jensen-Shannon optimum sits between them")
COMMAND = ("fdiv enumerate --env gridworld --rows 3 --cols 3 --horizon 6 --eps 0.28 --noise uniform_other "
           "--divergence kl,rkl,js,tv,hellinger --level state_action --json")


def _claim(cid: str, verdict: str) -> dict[str, Any]:
    return {"id": cid, "where": "Section 5.1, Table 1 (a) and Figure 3", "paper": LONG, "measured": LONG.upper(),
            "verdict": verdict, "readings": {"total": 24, "holds": 17, "ties": 2, "decided": 22},
            "where_holds": "noise=uniform, eps in [0.05, 0.49]; noise=uniform_other, eps in [0.1, 0.3]",
            "command": COMMAND}


def _report() -> dict[str, Any]:
    verdicts = ("holds", "holds under the default reading", "partly", "does not hold", "not run", "undecided")
    return {"figures": [{"id": "h2", "paths": ["/a/rather/long/path/to/the/reproduction/folder/quick/"
                                                 "h2-true-vs-estimated.png", "/a/rather/long/path/h2.pdf"]}],
            "report_html": "/a/rather/long/path/to/the/reproduction/folder/quick/report.html",
            "claims": [_claim(f"h1-bandit-control-noise-switch-point-{i}", v) for i, v in enumerate(verdicts)]}


def _lines(draw: Any, *args: Any) -> list[str]:
    out = io.StringIO()
    console = Console(file=out, width=WIDTH, color_system=None, legacy_windows=False)
    draw(*args, console)
    return out.getvalue().splitlines()


def test_claims_table_fits_80_columns() -> None:
    lines = _lines(render.render_reproduce, _report())
    wide = [(len(line), line) for line in lines if len(line) > WIDTH]
    assert not wide, wide
    text = "\n".join(lines)
    for verdict in ("partly", "does not hold", "not run"):
        assert verdict in text
    assert text.count("17 of") == len(_report()["claims"])
    assert "--json or --markdown" in text  # says where the full text is


def test_claims_in_full_in_markdown() -> None:
    md = render.claims_markdown(_report())
    for c in _report()["claims"]:
        assert c["paper"] in md and c["measured"] in md and c["where_holds"] in md and c["command"] in md


def test_summary_table_fits_80_columns() -> None:
    doc = {"out": "/a/rather/long/path/" * 6, "runs": [f"/results/Hopper-v5/rkl/seed{i}" * 3 for i in range(3)],
           "final_return": 3123.456789, "verdict": LONG, "missing": None}
    title = "mujoco sweep summary with a title longer than one line of eighty characters, to be wrapped"
    lines = _lines(lambda d, console: render.render_summary(d, console, title), doc)
    wide = [(len(line), line) for line in lines if len(line) > WIDTH]
    assert not wide, wide
