"""``report.html``: what ``fdiv reproduce`` writes beside its figures, opened in a real headless Chromium.

The browser tests drive Chromium over the DevTools protocol with a small standard-library websocket
client (no browser package to install), check that the page renders without a console error or a
failed load, that every figure has loaded (``naturalWidth > 0``) and that the claims table holds every
claim, and save a screenshot as a test artefact (``$FDIV_TEST_ARTEFACTS``, default ``test-artefacts/``).
Without a Chromium binary they skip, saying so; ``.ci/run`` installs Debian's ``chromium``.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import socket
import struct
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tabular_fdiv.paper import figures as F
from tabular_fdiv.paper.report_html import REPORT_NAME, StageClock, render_report_html, write_report_html

ROOT = Path(__file__).resolve().parents[1]
ARTEFACTS = Path(os.environ.get("FDIV_TEST_ARTEFACTS", ROOT / "test-artefacts"))
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _chromium() -> str | None:
    given = os.environ.get("FDIV_CHROMIUM")
    return given if given else next((p for p in map(shutil.which, BROWSERS) if p), None)


needs_chromium = pytest.mark.skipif(_chromium() is None, reason="no Chromium binary (apt-get install -y chromium, "
                                                                "or FDIV_CHROMIUM=/path/to/chrome)")


# ------------------------------------------------------------------ a minimal DevTools client
class _WebSocket:
    """Just enough RFC 6455 for the DevTools protocol: masked text frames out, (fragmented) frames in."""

    def __init__(self, url: str, timeout: float = 60.0):
        m = re.match(r"ws://([^:/]+):(\d+)(/.*)", url)
        assert m, url
        self.sock = socket.create_connection((m.group(1), int(m.group(2))), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {m.group(3)} HTTP/1.1\r\nHost: {m.group(1)}:{m.group(2)}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n")
                          .encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError("websocket: closed during the handshake")
            head += chunk
        assert head.split(b"\r\n", 1)[0].split()[1] == b"101", head

    def _read(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("websocket: closed")
            buf += chunk
        return buf

    def send(self, text: str) -> None:
        data, mask = text.encode(), os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
                                if n < 1 << 16 else bytes([0x80 | 127]) + struct.pack(">Q", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def recv(self) -> str:
        parts = []
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._read(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._read(8))[0]
            payload = self._read(n)
            op = b0 & 0x0F
            if op == 0x8:
                raise ConnectionError("websocket: closed by the browser")
            if op in (0x9, 0xA):  # ping / pong: not part of a message
                continue
            parts.append(payload)
            if b0 & 0x80:
                return b"".join(parts).decode()

    def close(self) -> None:
        self.sock.close()


class Browser:
    """Headless Chromium with one page, driven over the DevTools protocol; collects errors as they happen."""

    FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--disable-extensions", "--mute-audio",
             "--remote-debugging-port=0", "--remote-allow-origins=*")

    def __init__(self, binary: str):
        self.profile = tempfile.mkdtemp(prefix="fdiv-chromium-")
        self.proc = subprocess.Popen([binary, *self.FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 60
        while not (port_file.exists() and len(port_file.read_text().splitlines()) >= 2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.quit()
                raise RuntimeError("chromium did not start its DevTools endpoint")
            time.sleep(0.1)
        port = port_file.read_text().splitlines()[0]
        pages = []
        while not pages and time.monotonic() < deadline:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            time.sleep(0.1)
        self.ws = _WebSocket(pages[0]["webSocketDebuggerUrl"])
        self.next_id, self.events, self.errors = 0, [], []
        for method in ("Runtime.enable", "Log.enable", "Page.enable"):
            self.call(method)

    def _note(self, msg: dict[str, Any]) -> None:
        self.events.append(msg.get("method"))
        p = msg.get("params", {})
        if msg.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            self.errors.append("console: " + " ".join(str(a.get("value", a.get("description"))) for a in p["args"]))
        elif msg.get("method") == "Runtime.exceptionThrown":
            self.errors.append("exception: " + json.dumps(p.get("exceptionDetails", {}))[:500])
        elif msg.get("method") == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            self.errors.append(f"log ({e.get('source')}): {e.get('text')} {e.get('url', '')}")

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._note(msg)

    def wait_for(self, event: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while event not in self.events:
            if time.monotonic() > deadline:
                raise TimeoutError(event)
            self._note(json.loads(self.ws.recv()))

    def evaluate(self, expression: str) -> Any:
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        assert "exceptionDetails" not in res, res
        return res["result"]["value"]

    def quit(self) -> None:
        if getattr(self, "ws", None) is not None:
            try:
                self.call("Browser.close")
            except (ConnectionError, OSError, RuntimeError):
                pass
            self.ws.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        shutil.rmtree(self.profile, ignore_errors=True)


_INSPECT = """(async () => {
  await Promise.all([...document.images].map(i => i.decode().catch(() => null)));
  return {images: [...document.images].map(i => [i.alt, i.complete, i.naturalWidth]),
          claims: [...document.querySelectorAll('#claims tbody tr')].map(r => r.dataset.claim),
          sections: [...document.querySelectorAll('section[id^=claim-]')].length,
          title: document.title, height: document.documentElement.scrollHeight};
})()"""


def open_report(path: Path, shot: str) -> dict[str, Any]:
    """Open ``path`` in headless Chromium: what the page holds, the errors it raised, a screenshot saved."""
    browser = Browser(_chromium())
    try:
        browser.call("Emulation.setDeviceMetricsOverride", width=1280, height=1000, deviceScaleFactor=1, mobile=False)
        browser.call("Page.navigate", url=path.resolve().as_uri())
        browser.wait_for("Page.loadEventFired")
        seen = browser.evaluate(_INSPECT)
        png = base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        (ARTEFACTS / shot).write_bytes(png)
        browser.call("Runtime.evaluate", expression="1")  # drain events raised meanwhile
        return seen | {"errors": list(browser.errors), "screenshot": png}
    finally:
        browser.quit()


# ------------------------------------------------------------------ the page itself (no browser)
def _claim(cid: str, verdict: str = "holds", **extra: Any) -> dict[str, Any]:
    outcomes = [{"reading": {"noise": "uniform", "eps": 0.28}, "default": True, "holds": True, "tie": False},
                {"reading": {"noise": "none", "eps": 0.1}, "default": False, "holds": False, "tie": False},
                {"reading": {"noise": "none", "eps": 0.2}, "default": False, "holds": None, "tie": True}]
    return {"id": cid, "where": "Table 1 (a)", "paper": "RKL collapses", "measured": "RKL A, JS M", "verdict": verdict,
            "readings": {"total": 3, "holds": 1, "decided": 2}, "where_holds": "noise=uniform, eps=0.28",
            "default_reading": "noise=uniform, eps=0.28", "outcomes": outcomes, "command": f"fdiv {cid}"} | extra


def _report(tmp_path: Path) -> dict[str, Any]:
    x = np.linspace(0.0, 1.0, 20)
    fig = F.h2_figure({"kl": x + 0.1}, {"kl": x * 0.9 + 0.1}, {"kl": np.array([1])})
    png = tmp_path / "h2-true-vs-estimated.png"
    F.save_figure(fig, png, "png")
    claims = [_claim("h1-bandit"), _claim("h2", "partly", measured="a <b>bold</b> & 'quoted' claim"),
              _claim("appendix", "does not hold", outcomes=[])]
    return {"figures": [{"id": "h2-true-vs-estimated", "paths": [str(png), str(png.with_suffix(".pdf"))]}],
            "claims": claims, "settings": {"seed": 0, "check_cases": 12}}


def test_the_page_is_self_contained(tmp_path):
    page = render_report_html(_report(tmp_path), stages=[("H1 bandit", 1.25), ("figures", 3.0)], quick=True)
    assert "<script" not in page and not re.search(r"""(src|href)=['"]?(https?:)?//""", page)
    assert "Content-Security-Policy" in page and "default-src 'none'" in page
    srcs = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    assert len(srcs) == 1 and base64.b64decode(srcs[0]).startswith(b"\x89PNG\r\n\x1a\n")


def test_the_page_holds_every_claim_its_readings_settings_versions_and_times(tmp_path):
    rep = _report(tmp_path)
    page = render_report_html(rep, stages=[("H1 bandit", 1.25), ("figures", 3.0)], quick=True,
                              package_versions={"python": "3.11.9", "numpy": "2.0.0"})
    rows = re.findall(r"<tr data-claim='([^']+)'>", page)
    assert rows == [c["id"] for c in rep["claims"]]
    for c in rep["claims"]:
        assert f"<code>fdiv {c['id']}</code>" in page and f"id='claim-{c['id']}'" in page
    assert "a &lt;b&gt;bold&lt;/b&gt; &amp; &#x27;quoted&#x27; claim" in page  # text, never markup
    assert page.count("<tr class='ok'>") == 2 and page.count("<tr class='bad'>") == 2  # two claims' matrices
    assert page.count("<tr class='tie'>") == 2 and "Measured once, as stated" in page
    assert "<td>seed</td><td>0</td>" in page and "<td>check_cases</td><td>12</td>" in page
    assert "<td>numpy</td><td>2.0.0</td>" in page and "<td>H1 bandit</td><td>1.2 s</td>" in page
    assert "<td>total</td><td>4.2 s</td>" in page and "fdiv reproduce --quick" in page


def test_stage_clock_times_each_stage_and_passes_progress_on():
    ticks = iter([0.0, 2.0, 5.0, 5.5, 6.0, 9.0])
    seen = []
    clock = StageClock(lambda d, t, s: seen.append((d, t, s)), clock=lambda: next(ticks))
    clock(0, 10, "a")      # a starts at 0
    clock(3, 10, "a")      # ... still a at 2
    clock(3, 10, "b")      # b starts at 5: a ends there
    clock(10, 10, "b")     # b at 5.5
    with clock.stage("figures"):  # 6 .. 9
        pass
    assert clock.times() == [("a", 5.0), ("b", 1.0), ("figures", 3.0)]
    assert seen == [(0, 10, "a"), (3, 10, "a"), (3, 10, "b"), (10, 10, "b")]


def test_reproduce_writes_report_html_beside_its_figures(tmp_path, monkeypatch):
    """The call site: reproduce_report times the stages and writes report.html into --out (experiments replaced)."""
    from tabular_fdiv.paper import reproduce

    rep = _report(tmp_path)

    def experiments(settings, progress=None):
        progress(0, 2, "H1 bandit")
        progress(2, 2, "H1 bandit")
        return {}

    monkeypatch.setattr(reproduce, "run_experiments", experiments)
    monkeypatch.setattr(reproduce, "write_figures", lambda data, out: rep["figures"])
    monkeypatch.setattr(reproduce, "claims", lambda data: rep["claims"])
    out = tmp_path / "out"
    res = reproduce.reproduce_report(out, quick=True)
    assert res["report_html"] == str(out / REPORT_NAME)
    page = (out / REPORT_NAME).read_text()
    assert re.findall(r"<tr data-claim='([^']+)'>", page) == ["h1-bandit", "h2", "appendix"]
    assert "<td>H1 bandit</td>" in page and "<td>figures</td>" in page and "<td>claims</td>" in page
    assert not list(out.glob(".tmp-*")) and not list(out.glob(".fdiv-*"))
    assert "report_html" not in reproduce.reproduce_report(quick=True, figures=False)


def test_write_report_html_goes_through_the_one_writer(tmp_path):
    """Atomic, the user's umask, and an existing report.html replaced only with ``force``."""
    from tabular_fdiv.errors import FdivError
    from tabular_fdiv.outputs import file_mode

    rep = _report(tmp_path)
    first = write_report_html(rep, tmp_path)
    rep["claims"] = rep["claims"][:1]
    with pytest.raises(FdivError, match="report.html' exists"):
        write_report_html(rep, tmp_path)
    assert re.findall(r"data-claim='([^']+)'", first.read_text()) == ["h1-bandit", "h2", "appendix"]
    second = write_report_html(rep, tmp_path, force=True)
    assert first == second and re.findall(r"data-claim='([^']+)'", second.read_text()) == ["h1-bandit"]
    assert second.stat().st_mode & 0o777 == file_mode() and not list(tmp_path.glob(".fdiv-*"))


# ------------------------------------------------------------------ in a real browser
@needs_chromium
def test_the_page_renders_in_headless_chromium(tmp_path):
    rep = _report(tmp_path)
    path = write_report_html(rep, tmp_path, stages=[("figures", 1.0)])
    seen = open_report(path, "report-synthetic.png")
    assert seen["errors"] == []
    assert seen["claims"] == [c["id"] for c in rep["claims"]] and seen["sections"] == len(rep["claims"])
    assert seen["images"] and all(ok and width > 0 for _, ok, width in seen["images"])
    assert seen["screenshot"].startswith(b"\x89PNG") and len(seen["screenshot"]) > 10_000


@needs_chromium
def test_the_browser_check_sees_a_broken_page(tmp_path):
    """The check can fail: a missing image and an external reference (refused by the page's policy) are errors."""
    rep = _report(tmp_path)
    page = render_report_html(rep).replace("<h2>Figures</h2>", "<h2>Figures</h2><img alt='broken' src='data:image/png;"
                                           "base64,AAAA'><img alt='far' src='https://example.invalid/x.png'>")
    path = tmp_path / "broken.html"
    path.write_text(page)
    seen = open_report(path, "report-broken.png")
    widths = {alt: width for alt, _, width in seen["images"]}
    assert widths["broken"] == 0 and widths["far"] == 0
    assert any("Content Security Policy" in e or "Content-Security-Policy" in e for e in seen["errors"]), seen["errors"]


@needs_chromium
def test_the_report_of_a_quick_reproduction_renders(quick_reproduction):
    """``fdiv reproduce --quick``'s own report.html: every claim in the table, every figure loaded, no error."""
    from tabular_fdiv.paper.reproduce import FIGURE_IDS

    res, _ = quick_reproduction
    seen = open_report(Path(res["report_html"]), "report-quick.png")
    assert seen["errors"] == []
    assert seen["claims"] == [c["id"] for c in res["claims"]] and len(seen["claims"]) >= 12
    assert sorted(alt for alt, _, _ in seen["images"]) == sorted(f["id"] for f in res["figures"])
    assert {f["id"] for f in res["figures"]} >= set(FIGURE_IDS) - {"mujoco"}
    assert all(ok and width > 0 for _, ok, width in seen["images"])
