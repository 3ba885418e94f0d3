"""onearm serve in a real browser: headless Chromium (Debian's chromium package) driven by
Playwright against a real server on 127.0.0.1, while runs are written with the real RunLog
or trained by real ``onearm train`` processes.

With ONEARM_SCREENSHOT set, also writes docs/img/serve.png (the README's picture)."""

from __future__ import annotations

import http.server
import json
import os
import shutil
import threading
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="needs the serve extra: pip install 'onearm[serve]'")
pytest.importorskip("uvicorn", reason="needs the serve extra: pip install 'onearm[serve]'")
pw = pytest.importorskip("playwright.sync_api",
                         reason="needs Playwright's Python package: pip install playwright")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not os.access(CHROMIUM, os.X_OK):
    pytest.skip("needs the chromium browser: apt-get install chromium (scripts/test installs "
                "it when run as root)", allow_module_level=True)

from servetools import Replay, base, end, make_run, start_long, wait_for  # noqa: E402

from onearm.cli.serve import Server, bind  # noqa: E402
from onearm.records import lock_holder, mark_stopped  # noqa: E402


ROOT = Path(__file__).resolve().parents[2]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        # a name an attacker's DNS points at this machine (rebinding)
        "--host-resolver-rules=MAP evil.example 127.0.0.1"]
WAIT_MS = 15_000


@pytest.fixture(scope="module")
def browser():
    with pw.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def runs(tmp_path) -> Path:
    """An empty runs folder (the conftest's holds a finished run): each test puts in it
    the runs it shows."""
    root = tmp_path / "runs"
    root.mkdir()
    return root


def open_page(browser, url: str, init_script: str | None = None, width: int = 1280):
    context = browser.new_context(viewport={"width": width, "height": 900})
    if init_script:
        context.add_init_script(init_script)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.errors = errors
    return page


def state_of(page) -> str | None:
    return page.get_attribute("#run", "data-state")


def wait_state(page, state: str):
    page.wait_for_selector(f'#run[data-state="{state}"]', timeout=WAIT_MS)


def wait_rows(page, n: int):
    page.wait_for_function(
        """n => document.querySelector('#evolution').dataset.points == String(n)
              && document.querySelector('#errors').dataset.points == String(n)""",
        arg=n, timeout=WAIT_MS)


def last_table_generation(page) -> str:
    return page.eval_on_selector("#table tbody", "b => b.rows.length ? "
                                 "b.rows[b.rows.length - 1].cells[0].textContent : ''")


def test_the_run_list_shows_each_state(browser, live, runs, finished):
    make_run(runs / "conv", generations=200)
    shutil.copytree(finished, runs / "notc")
    going = Replay(finished, runs / "going")
    going.step(2)
    for name, reason in (("stop", "stopped"), ("fault", "hardware_fault")):
        r = Replay(finished, runs / name)
        r.step(3)
        r.close()
        mark_stopped(runs / name, reason, "IMU lost" if reason == "hardware_fault" else "Ctrl-C")
    (runs / "not-a-run").mkdir()
    page = open_page(browser, live.url)
    try:
        for name, state in (("conv", "converged"), ("notc", "not_converged"),
                            ("going", "running"), ("stop", "stopped"),
                            ("fault", "hardware_fault")):
            page.wait_for_selector(f'#run-list li[data-run="{name}"][data-state="{state}"]',
                                   timeout=WAIT_MS)
        assert page.locator("#run-list li").count() == 5
        page.click('#run-list li[data-run="fault"]')
        wait_state(page, "hardware_fault")
        assert page.text_content("#run-why") == "IMU lost"
        assert page.is_enabled("#resume") and not page.is_enabled("#stop")
        going.close()  # the list follows: going is no longer running
        page.wait_for_selector('#run-list li[data-run="going"][data-state="stopped"]',
                               timeout=WAIT_MS)
        assert page.errors == []
    finally:
        going.close()
        page.context.close()


@pytest.mark.slow
def test_the_table_and_figures_fill_as_generations_land(browser, live, runs, finished):
    rep = Replay(finished, runs / "going")
    page = open_page(browser, f"{live.url}#run=going")
    try:
        wait_state(page, "running")
        wait_rows(page, 0)
        before = page.eval_on_selector("#evolution", "c => c.toDataURL()")
        for g in range(1, 8):
            rep.step()
            wait_rows(page, g)
            assert last_table_generation(page) == str(g)
            page.wait_for_selector(f'#stroke[data-generation="{g}"]', timeout=WAIT_MS)
        # the table keeps the paper's rows: 1-5 and the last
        assert page.eval_on_selector_all("#table tbody tr", "rs => rs.map(r => r.cells[0]"
                                         ".textContent)") == ["1", "2", "3", "4", "5", "7"]
        assert page.eval_on_selector("#evolution", "c => c.toDataURL()") != before
        assert "shoulder" in page.text_content("#stroke-caption")
        rep.finish()
        wait_state(page, "not_converged")
        wait_rows(page, 12)
        assert "not converged after 12 generations" in page.text_content("#summary")
        assert page.errors == []
    finally:
        rep.close()
        page.context.close()


@pytest.mark.slow
def test_stop_needs_the_token_then_resume_continues(browser, live, runs):
    proc = start_long(runs, "long")
    page = open_page(browser, base(live) + "/#run=long")  # no token in the address
    try:
        wait_for(lambda: lock_holder(runs / "long") == proc.pid, what="the run to start")
        wait_state(page, "running")
        page.click("#stop")
        page.wait_for_selector("#control-msg.error", timeout=WAIT_MS)
        assert "token" in page.text_content("#control-msg")
        assert proc.poll() is None and state_of(page) == "running"
        page.fill("#token", live.token)
        page.dispatch_event("#token", "change")
        page.click("#stop")
        wait_state(page, "stopped")
        assert proc.wait(20) == 130  # ended as Ctrl-C ends it: records complete
        rows = page.get_attribute("#evolution", "data-points")
        page.click("#resume")
        wait_state(page, "running")
        page.wait_for_function("n => +document.querySelector('#evolution').dataset.points > n",
                               arg=int(rows), timeout=WAIT_MS)
        page.click("#stop")
        wait_state(page, "stopped")
        assert page.errors == []
    finally:
        end(proc, runs / "long")
        page.context.close()


def test_a_run_with_torn_records(browser, live, runs, finished):
    rep = Replay(finished, runs / "torn")
    rep.step(4)
    csv_path, nets = runs / "torn" / "generations.csv", runs / "torn" / "networks.jsonl"
    row5 = (finished / "generations.csv").read_text().splitlines()[5] + "\n"
    with open(csv_path, "a") as f:
        f.write(row5[:17])  # killed mid-line
    with open(nets, "a") as f:
        f.write('{"generation": 5, "netw')
    page = open_page(browser, f"{live.url}#run=torn")
    try:
        wait_rows(page, 4)
        assert last_table_generation(page) == "4"
        page.wait_for_selector('#stroke[data-generation="4"]', timeout=WAIT_MS)
        with open(csv_path, "a") as f:
            f.write(row5[17:])  # the rest of the line lands
        wait_rows(page, 5)
        assert last_table_generation(page) == "5"
        assert page.errors == []
    finally:
        rep.close()
        page.context.close()


def hub_clients(server, key: str) -> int:
    ch = server.app.state.hub.channels.get(key)
    return 0 if ch is None else len(ch.queues)


@pytest.mark.slow  # twenty browser pages: the number is the point
def test_twenty_clients_at_once_and_one_that_drops(browser, live, runs, finished):
    rep = Replay(finished, runs / "many")
    rep.step(1)
    pages = [open_page(browser, f"{live.url}#run=many") for _ in range(20)]
    try:
        for p in pages:
            wait_rows(p, 1)
        wait_for(lambda: hub_clients(live, "many") == 20, what="20 clients")
        rep.step(2)
        for p in pages:
            wait_rows(p, 3)
        gone = pages.pop()
        gone.context.close()  # a client that drops without a word
        wait_for(lambda: hub_clients(live, "many") == 19, what="the dropped client to go")
        rep.step()
        for p in pages:
            wait_rows(p, 4)
            assert p.errors == []
    finally:
        rep.close()
        for p in pages:
            p.context.close()


def test_report_figures_and_animation_appear_once_made(browser, live, runs, tmp_path):
    pytest.importorskip("mujoco", reason="the animation needs a run in the simulator")
    pytest.importorskip("matplotlib", reason="the report figures need matplotlib")
    from onearm.reports.animate import animate
    from onearm.reports.run_report import report

    make_run(runs / "sim", generations=2, task="crawl", robot="sim", explore_strokes=2)
    page = open_page(browser, f"{live.url}#run=sim")
    try:
        wait_rows(page, 2)
        assert page.is_hidden("#report-section")
        report(runs / "sim")
        animate(runs / "sim", max_frames=20)
        for name in ("evolution.png", "errors.png", "crawl.gif"):
            page.wait_for_function(
                "n => { const i = document.querySelector(`#report img[data-name='${n}']`);"
                " return i && i.complete && i.naturalWidth > 100; }", arg=name, timeout=WAIT_MS)
        assert page.errors == []
    finally:
        page.context.close()


# -- one test per attack class: the page in Chromium after each ----------------------------------
def test_a_rebinding_name_gets_neither_the_page_nor_the_runs(browser, live, runs, finished):
    shutil.copytree(finished, runs / "done")
    port = live.sock.getsockname()[1]
    page = open_page(browser, f"http://evil.example:{port}/")
    try:  # the attacker's page on a name resolving to this machine
        body = page.text_content("body")
        assert "is not an address of this server" in body and "done" not in body
        got = page.evaluate("""() => Promise.all(["/api/runs", "/api/run?run=done"].map(
            (u) => fetch(u).then(async (r) => [r.status, await r.text()])))""")
        assert [g[0] for g in got] == [403, 403]
        assert all('"runs"' not in g[1] and "config" not in g[1] for g in got)
    finally:
        page.context.close()
    page = open_page(browser, live.url)  # the server's own address still works
    try:
        page.wait_for_selector('#run-list li[data-run="done"]', timeout=WAIT_MS)
    finally:
        page.context.close()


def test_another_page_cannot_frame_it(browser, live, runs, finished):
    shutil.copytree(finished, runs / "done")
    decoy = (f'<button id="decoy">win a prize</button><iframe id="f" src="{live.url}'
             '#run=done" onload="this.dataset.loaded = 1" '
             'style="opacity:0.01;position:absolute;top:0;left:0"></iframe>').encode()

    class Decoy(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(decoy)))
            self.end_headers()
            self.wfile.write(decoy)

        def log_message(self, *args):
            pass

    site = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Decoy)  # another local port
    threading.Thread(target=site.serve_forever, daemon=True).start()
    context = browser.new_context()
    page = context.new_page()
    try:
        page.goto(f"http://127.0.0.1:{site.server_address[1]}/")
        page.wait_for_selector("#f[data-loaded]", state="attached", timeout=WAIT_MS)
        framed = [f for f in page.frames if f is not page.main_frame]
        assert len(framed) == 1
        assert framed[0].query_selector("#run-list") is None  # the page never ran in it
        assert framed[0].query_selector("#stop") is None
    finally:
        context.close()
        site.shutdown()


def test_the_page_works_when_local_storage_throws(browser, live, runs, finished):
    shutil.copytree(finished, runs / "done")
    blocked = ("Object.defineProperty(window, 'localStorage', { get() { throw new "
               "DOMException('site data blocked', 'SecurityError'); } });")
    page = open_page(browser, f"{live.url}#run=done", init_script=blocked)
    try:
        wait_state(page, "not_converged")
        page.wait_for_selector('#run-list li[data-run="done"]', timeout=WAIT_MS)
        page.wait_for_selector("#link.up", timeout=WAIT_MS)
        assert page.input_value("#token") == live.token  # kept in the field instead
        wait_rows(page, 12)
        assert page.errors == []
    finally:
        page.context.close()


@pytest.mark.parametrize("fragment", ["#run=%E0%A4%A", "#run=%", "#run=", "#run=..%2F..%2Fetc",
                                      "#xrun=done", "#run=nosuch"])
def test_a_malformed_fragment_chooses_no_run_and_throws_nothing(browser, live, runs, finished,
                                                                fragment):
    shutil.copytree(finished, runs / "done")
    page = open_page(browser, base(live) + "/" + fragment)
    try:
        page.wait_for_selector('#run-list li[data-run="done"]', timeout=WAIT_MS)
        page.wait_for_selector("#link.up", timeout=WAIT_MS)
        page.click('#run-list li[data-run="done"]')  # and the page still works
        wait_state(page, "not_converged")
        assert page.errors == []
    finally:
        page.context.close()


def test_a_damaged_run_is_shown_as_damaged_and_nothing_of_the_last(browser, live, runs,
                                                                   finished):
    shutil.copytree(finished, runs / "good")
    shutil.copytree(finished, runs / "bad")
    with open(runs / "bad" / "generations.csv", "a") as f:
        f.write("13,41.2\n")  # a short row
    shutil.copytree(finished, runs / "list")
    (runs / "list" / "config.json").write_text("[1, 2]")
    page = open_page(browser, f"{live.url}#run=good")
    try:
        wait_state(page, "not_converged")
        wait_rows(page, 12)
        assert "not converged after 12" in page.text_content("#summary")
        page.click('#run-list li[data-run="bad"]')
        wait_state(page, "damaged")
        assert "generations.csv row 13 has 2 cells" in page.text_content("#run-why")
        assert page.text_content("#summary").startswith("The records of this run cannot be read")
        assert page.text_content("#run-state") == "damaged records"
        assert page.eval_on_selector("#table tbody", "b => b.rows.length") == 0
        assert page.is_hidden("#figures") and page.is_hidden("#table-section")
        page.wait_for_selector('#run-list li[data-run="bad"][data-state="damaged"]',
                               timeout=WAIT_MS)  # the list too, once its rows were read
        assert not page.is_enabled("#resume") and not page.is_enabled("#stop")
        page.wait_for_selector('#run-list li[data-run="list"][data-state="damaged"]',
                               timeout=WAIT_MS)
        page.click('#run-list li[data-run="list"]')
        # the state is "damaged" already (the last run's): wait for this run's own reason
        page.wait_for_function("() => document.querySelector('#run-why').textContent"
                               ".includes('config.json holds no settings')", timeout=WAIT_MS)
        assert page.text_content("#run-state") == "damaged records"
        assert page.errors == []
    finally:
        page.context.close()


def test_a_run_that_cannot_reach_is_shown_so_and_offers_no_resume(browser, live, runs,
                                                                  finished):
    shutil.copytree(finished, runs / "far")
    res = json.loads((runs / "far" / "result.json").read_text())
    (runs / "far" / "result.json").write_text(json.dumps(
        {**res, "status": "cannot_reach", "reason": "cannot_reach"}))
    page = open_page(browser, f"{live.url}#run=far")
    try:
        wait_state(page, "cannot_reach")
        assert page.text_content("#run-state") == "cannot reach"
        assert not page.is_enabled("#resume")
        assert page.text_content('#run-list li[data-run="far"] .state') == "cannot reach"
        assert page.errors == []
    finally:
        page.context.close()


def test_labels_in_words_and_the_wide_table_fits_or_scrolls(browser, live, runs, tmp_path):
    pytest.importorskip("mujoco", reason="a crawl run in the simulator")
    make_run(runs / "far", generations=2, task="crawl", robot="sim", distance="max",
             explore_strokes=2)
    page = open_page(browser, f"{live.url}#run=far")
    try:
        wait_rows(page, 2)
        fits = "t => t.parentElement.scrollWidth <= t.parentElement.clientWidth"
        assert page.eval_on_selector("#table", fits)  # a laptop's width: every column seen
        assert page.is_hidden("#table-hint")
        page.set_viewport_size({"width": 700, "height": 900})
        page.wait_for_selector("#table-hint", state="visible", timeout=WAIT_MS)
        series = page.get_attribute("#errors", "data-series")
        # --distance max: no distance error; the dx panel draws the dx itself
        assert "dx measured (cm), the farther the better:2" in series, series
        assert "Error heading (°)" in series and "error_heading_deg" not in series
        assert "Servo 1 reached (°)" in page.get_attribute("#evolution", "data-series")
        box = page.eval_on_selector("#table", "t => [t.parentElement.scrollWidth, "
                                    "t.parentElement.clientWidth, "
                                    "getComputedStyle(t.parentElement).overflowX]")
        assert box[0] > box[1] and box[2] == "auto"  # wider than the page: it scrolls
        assert page.eval_on_selector("#table td", "c => getComputedStyle(c).position") \
            == "sticky"  # the generation column stays in view
        assert page.evaluate("document.documentElement.scrollWidth <= innerWidth")
        assert page.errors == []
    finally:
        page.context.close()


@pytest.mark.skipif(not os.environ.get("ONEARM_SCREENSHOT"),
                    reason="set ONEARM_SCREENSHOT=1 to write docs/img/serve.png")
def test_screenshot_for_the_readme(browser, runs, tmp_path):
    pytest.importorskip("mujoco", reason="the screenshot shows a crawl in the simulator")
    src = make_run(tmp_path / "crawl", generations=6, task="crawl", robot="sim")
    shutil.copytree(src, runs / "crawl-done")
    rep = Replay(src, runs / "crawl-sim-seed0")
    n = rep.step(min(4, len(rep.rows)))  # the crawl may converge within 4 generations
    server = Server(runs, None, bind("127.0.0.1", 0), "127.0.0.1").start()
    page = open_page(browser, f"{server.url}#run=crawl-sim-seed0")
    try:
        wait_rows(page, n)
        page.wait_for_selector(f'#stroke[data-generation="{n}"]', timeout=WAIT_MS)
        page.wait_for_function("() => document.querySelector('#stroke').dataset.frame == "
                               "String(strokeAnim.st.key)", timeout=WAIT_MS)
        page.evaluate("() => { if (strokeAnim) cancelAnimationFrame(strokeAnim.raf); "
                      "strokeAnim = null; }")
        out = ROOT / "docs" / "img" / "serve.png"
        page.screenshot(path=str(out), clip={"x": 0, "y": 0, "width": 1280, "height": 900})
        assert out.stat().st_size > 10_000
    finally:
        rep.close()
        page.context.close()
        server.stop()
