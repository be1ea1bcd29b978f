"""``report.html``: the reproduction on one self-contained page, written by ``fdiv reproduce`` beside its figures.

The page needs nothing but itself: every figure is embedded as a base64 PNG, the style is inline, there is
no script, and a Content-Security-Policy forbids the browser to fetch anything (so a stray external
reference shows up as a console error, which the headless-browser test looks for).  It holds

* the claims table: each claim, where the paper makes it, what it says, the verdict, how many readings
  hold and where, and the command that reproduces its number;
* per claim, what was measured and its readings matrix (one row per reading, whether the claim holds);
* the settings and seed of the run, the versions of Python and the numerical libraries, and the time
  each stage took (:class:`StageClock`);
* every figure.
"""

from __future__ import annotations

import base64
import html
import platform
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["StageClock", "versions", "render_report_html", "write_report_html", "REPORT_NAME"]

#: The report's file name inside the output folder.
REPORT_NAME = "report.html"

#: The distributions whose versions the report lists.
_PACKAGES = ("tabular-fdiv", "numpy", "scipy", "cvxpy", "matplotlib", "typer", "rich")


class StageClock:
    """A ``progress(done, total, stage)`` callback that also times each stage, passing every call through.

    :func:`~tabular_fdiv.paper.reproduce.run_experiments` reports each stage's start under its name; a
    stage ends where the next one starts (or at the last report).  :meth:`stage` times a block by hand.
    """

    def __init__(self, progress: Callable[..., None] | None = None, clock: Callable[[], float] = time.perf_counter):
        self._progress, self._clock = progress, clock
        self._spans: dict[str, list[float]] = {}
        self._order: list[str] = []
        self._current: str | None = None

    def _seen(self, name: str) -> None:
        now = self._clock()
        if self._current is not None and self._current != name:  # the running stage ends where another starts
            self._spans[self._current][1] = now
        if name not in self._spans:
            self._spans[name] = [now, now]
            self._order.append(name)
        self._spans[name][1] = now
        self._current = name

    def __call__(self, done: int, total: int, stage: str | None = None) -> None:
        if stage:
            self._seen(stage)
        if self._progress is not None:
            self._progress(done, total, stage)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name``."""
        self._seen(name)
        try:
            yield
        finally:
            self._spans[name][1] = self._clock()

    def times(self) -> list[tuple[str, float]]:
        """``[(stage, seconds)]`` in the order the stages ran."""
        return [(name, self._spans[name][1] - self._spans[name][0]) for name in self._order]


def versions() -> dict[str, str]:
    """Python, the platform and each numerical library's installed version (``not installed`` where absent)."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:2rem auto;max-width:78rem;padding:0 1rem;
color:#1b1b1b;line-height:1.4}
h1{font-size:1.6rem}h2{font-size:1.25rem;margin-top:2rem;border-bottom:1px solid #ddd}h3{font-size:1.05rem}
table{border-collapse:collapse;margin:.5rem 0 1rem;font-size:.85rem}
th,td{border:1px solid #ccc;padding:.25rem .5rem;vertical-align:top;text-align:left}
th{background:#f3f3f3}code{font-size:.8rem;background:#f6f6f6;padding:0 .2rem;word-break:break-word}
.verdict{font-weight:600}#claims td:first-child,#claims td:nth-child(5){white-space:nowrap}
#claims td:nth-child(3){min-width:12rem}.v-holds{color:#0a6b2b}.v-partly{color:#8a5a00}
.v-no{color:#a40e0e}.v-other{color:#555}
.ok{background:#e3f4e6}.bad{background:#fbe4e4}.tie{background:#f3f3f3}
figure{display:inline-block;margin:.5rem;vertical-align:top;max-width:48%}
figure img{max-width:100%;height:auto;border:1px solid #eee}figcaption{font-size:.8rem;color:#444}
.meta td:first-child{font-weight:600}
"""

#: The page may load nothing: only its own inline style and data: images.
_CSP = "default-src 'none'; img-src data:; style-src 'unsafe-inline'"


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _verdict_class(v: str) -> str:
    if v.startswith("holds"):
        return "v-holds"
    if v == "partly":
        return "v-partly"
    if v == "does not hold":
        return "v-no"
    return "v-other"


def _claims_table(claims: Sequence[Mapping[str, Any]]) -> str:
    rows = ["<table id='claims'><thead><tr><th>claim</th><th>where</th><th>the paper says</th><th>verdict</th>"
            "<th>readings</th><th>where it holds</th><th>command</th></tr></thead><tbody>"]
    for c in claims:
        r = c.get("readings", {})
        v = str(c.get("verdict", ""))
        rows.append(f"<tr data-claim='{_e(c['id'])}'><td><a href='#claim-{_e(c['id'])}'><code>{_e(c['id'])}</code>"
                    f"</a></td><td>{_e(c.get('where', ''))}</td><td>{_e(c.get('paper', ''))}</td>"
                    f"<td class='verdict {_verdict_class(v)}'>{_e(v)}</td>"
                    f"<td>{_e(r.get('holds', 0))} of {_e(r.get('total', 0))}</td>"
                    f"<td>{_e(c.get('where_holds', ''))}</td><td><code>{_e(c.get('command', ''))}</code></td></tr>")
    rows.append("</tbody></table>")
    return "\n".join(rows)


def _readings_matrix(outcomes: Sequence[Mapping[str, Any]]) -> str:
    """One row per reading: its choices, whether it is the default, whether the claim holds there."""
    if not outcomes:
        return "<p>Measured once, as stated (no readings to vary).</p>"
    keys: list[str] = []
    for o in outcomes:
        keys += [k for k in o.get("reading", {}) if k not in keys]
    head = "".join(f"<th>{_e(k)}</th>" for k in keys)
    rows = [f"<table class='readings'><thead><tr>{head}<th>default</th><th>holds</th></tr></thead><tbody>"]
    for o in outcomes:
        holds, tie = o.get("holds"), bool(o.get("tie", False))
        cls, word = (("ok", "yes") if holds else ("bad", "no")) if holds is not None else \
            ("tie", "tie" if tie else "undecided")
        cells = "".join(f"<td>{_e(o.get('reading', {}).get(k, '-'))}</td>" for k in keys)
        rows.append(f"<tr class='{cls}'>{cells}<td>{'default' if o.get('default') else ''}</td><td>{word}</td></tr>")
    rows.append("</tbody></table>")
    return "\n".join(rows)


def _claim_sections(claims: Sequence[Mapping[str, Any]]) -> str:
    parts = []
    for c in claims:
        parts.append(f"<section id='claim-{_e(c['id'])}'><h3><code>{_e(c['id'])}</code>: "
                     f"<span class='verdict {_verdict_class(str(c.get('verdict', '')))}'>{_e(c.get('verdict', ''))}"
                     f"</span></h3><p><b>The paper</b> ({_e(c.get('where', ''))}): {_e(c.get('paper', ''))}</p>"
                     f"<p><b>Measured</b>: {_e(c.get('measured', ''))}</p>"
                     f"<p><b>Default reading</b>: {_e(c.get('default_reading', '-'))}. <b>Command</b>: "
                     f"<code>{_e(c.get('command', ''))}</code></p>"
                     f"{_readings_matrix(c.get('outcomes') or [])}</section>")
    return "\n".join(parts)


def _key_values(table_id: str, items: Mapping[str, Any] | Sequence[tuple[str, Any]]) -> str:
    pairs = items.items() if isinstance(items, Mapping) else items
    rows = "".join(f"<tr><td>{_e(k)}</td><td>{_e(v)}</td></tr>" for k, v in pairs)
    return f"<table class='meta' id='{table_id}'><tbody>{rows}</tbody></table>"


def _figures(figures: Sequence[Mapping[str, Any]]) -> str:
    parts = []
    for f in figures:
        png = next((Path(p) for p in f.get("paths", []) if str(p).endswith(".png")), None)
        if png is None or not png.is_file():
            continue
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        parts.append(f"<figure id='figure-{_e(f['id'])}'><img alt='{_e(f['id'])}' src='data:image/png;base64,{data}'>"
                     f"<figcaption>{_e(f['id'])} (<code>{_e(png.name)}</code>, PDF beside it)</figcaption></figure>")
    return "\n".join(parts) or "<p>No figures were written.</p>"


def render_report_html(report: Mapping[str, Any], *, stages: Sequence[tuple[str, float]] = (),
                       quick: bool = False, package_versions: Mapping[str, str] | None = None) -> str:
    """The page for a :func:`~tabular_fdiv.paper.reproduce.reproduce_report` result (figures read from their
    paths and embedded)."""
    settings = dict(report.get("settings", {}))
    claims = list(report.get("claims", []))
    total = sum(s for _, s in stages)
    stage_rows = [(name, f"{sec:.1f} s") for name, sec in stages] + ([("total", f"{total:.1f} s")] if stages else [])
    run = "fdiv reproduce" + (" --quick" if quick else "")
    run += f" --seed {settings['seed']}" if settings.get("seed") else ""
    tally: dict[str, int] = {}
    for c in claims:
        tally[c.get("verdict", "")] = tally.get(c.get("verdict", ""), 0) + 1
    summary = "; ".join(f"{n} {_e(v)}" for v, n in tally.items())
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>tabular-fdiv: the reproduction of Imitation Learning as f-Divergence Minimization</title>
<style>{_CSS}</style></head><body>
<h1>Imitation Learning as f-Divergence Minimization, reproduced</h1>
<p>Every claim of Ke et al. (WAFR 2020) as measured by <code>{_e(run)}</code>
({'the quick run: reduced settings' if quick else 'the full run'}), {len(claims)} claims: {summary}.
Each verdict is computed over the claim's readings (the choices the paper leaves open), never typed.</p>
<h2>Claims</h2>
{_claims_table(claims)}
<h2>The run</h2>
<h3>Settings and seed</h3>
{_key_values("settings", settings)}
<h3>Time per stage</h3>
{_key_values("stages", stage_rows) if stages else "<p>Not timed.</p>"}
<h3>Versions</h3>
{_key_values("versions", package_versions if package_versions is not None else versions())}
<h2>Each claim and its readings</h2>
{_claim_sections(claims)}
<h2>Figures</h2>
{_figures(report.get("figures", []))}
</body></html>
"""


def write_report_html(report: Mapping[str, Any], out: Any, *, stages: Sequence[tuple[str, float]] = (),
                      quick: bool = False, force: bool = False) -> Path:
    """Write :func:`render_report_html` to ``out/report.html`` through the one writer
    (:mod:`tabular_fdiv.outputs`: atomic, never over an existing file unless ``force``); ``out`` a folder
    or a checked :class:`~tabular_fdiv.outputs.DirDestination`."""
    from .. import outputs

    dest = out if isinstance(out, outputs.DirDestination) else outputs.output_dir(out, "out", force=force)
    return dest.file(REPORT_NAME).write_text(render_report_html(report, stages=stages, quick=quick))
