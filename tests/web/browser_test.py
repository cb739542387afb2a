"""The status page in a real browser: Debian's headless Chromium loads hullform-web's page
while the simulated cell runs a cycle (hullform-sim serve + hullformd, tests/scenarios/harness.py)
and the test reads what the browser shows: the daemon's state and a row of the iteration table.
A screenshot of the page stays in the test's build folder (status-page.png). Then, once the
head has finished a pass, /metrics from the real daemon counts heater-on seconds and store writes.

`browser_test.py BUILD_DIR ARTEFACTS_DIR`; exit 77 (skipped) when Chromium is missing or
cannot run here."""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "scenarios"))
import harness  # noqa: E402
from harness import check  # noqa: E402
from fake_daemon import FakeDaemon  # noqa: E402

SKIP = 77
ARTEFACTS = os.path.abspath(sys.argv[2] if len(sys.argv) > 2 else ".")
DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/plate.yaml")
ACTIVE = ("Starting", "Execute", "Completing", "Complete", "Holding", "Held")


def chromium_command(profile):
    browser = shutil.which("chromium")
    if browser is None:
        return None, "chromium is not installed (apt-get install chromium)"
    cmd = [browser, "--headless", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
           "--user-data-dir=" + profile]
    if os.geteuid() == 0:
        cmd.append("--no-sandbox")  # Chromium refuses to run as root inside its sandbox
    try:
        r = subprocess.run(cmd + ["--dump-dom", "data:text/html,<p id=x></p><script>"
                                  "document.getElementById('x').textContent='ran'</script>"],
                           capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, "chromium cannot run here: %s" % e
    if ">ran<" not in r.stdout:
        return None, "chromium cannot run here: exit %d: %s" % (r.returncode, r.stderr[-400:])
    return cmd, ""


def wait_iteration_row(cell, timeout_s=300.0):
    """The cycle's id and report once the report holds an iteration."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        status = cell.status()
        check(status["state"] not in ("Aborted", "Stopped", "Held"),
              "the cycle stopped early: %s" % json.dumps(status))
        if status["cycle_id"] is not None:
            report = json.loads(cell.ctl("report", str(status["cycle_id"])).stdout)
            if report["iterations"]:
                return status["cycle_id"], report
        time.sleep(0.2)
    raise harness.ScenarioFailed("no iteration within %.0f s" % timeout_s)


def start_web(build, socket_path):
    web = subprocess.Popen([os.path.join(build, "tools/hullform-web/hullform-web"),
                            "--socket", socket_path, "--listen", "127.0.0.1:0"],
                           stdout=subprocess.PIPE, text=True)
    return web, "http://%s/" % json.loads(web.stdout.readline())["listen"]


def refreshes_in_browser(build, browser, work):
    """The page's script redraws the view: a fake daemon answers Idle to the request the page
    is rendered from and Execute to every later one, so only the browser's refresh can show
    Execute."""
    calls = []

    def status(_args):
        calls.append(1)
        return {"state": "Idle" if len(calls) == 1 else "Execute", "phase": "", "plate_id": "",
                "cycle_id": None, "iteration": 0, "pass": 0, "passes": 0, "pass_fraction": 0.0,
                "last_max_mm": None, "last_rms_mm": None, "within_tolerance": False,
                "alarms": [], "max_iterations": 5, "links": {}}

    sock = os.path.join(work, "fake.sock")
    daemon = FakeDaemon(sock, {"status": status})
    web, url = start_web(build, sock)
    try:
        r = subprocess.run(browser + ["--virtual-time-budget=3000", "--dump-dom", url],
                           capture_output=True, text=True, timeout=120)
        state = re.search(r'<span id="state">([A-Za-z]+)</span>', r.stdout)
        check(state is not None and state.group(1) == "Execute",
              "the page did not redraw itself: it shows %s" % (state and state.group(1)))
    finally:
        web.terminate()
        web.wait(timeout=10)
        daemon.close()


def metric(text, name):
    for line in text.split("\n"):
        if line.startswith(name + " "):
            return float(line.split()[1])
    return None


def counters_after_a_pass(cell, url):
    """/metrics from the real daemon once the simulator's head has finished a pass: the heater
    was on (hullformd polls the head every 100 ms during a pass) and the store journalled it."""
    import urllib.request
    cell.wait_event(lambda e: e.get("device") == "head" and e["event"] == "pass_done", 300,
                    "a pass done by the head")
    deadline = time.time() + 30
    while True:
        text = urllib.request.urlopen(url + "metrics", timeout=10).read().decode()
        heater_s = metric(text, "hullform_heater_on_seconds_total")
        writes = metric(text, "hullform_store_writes_total")
        if (heater_s or 0) > 0 or time.time() > deadline:
            break
        time.sleep(0.2)
    check(heater_s is not None and heater_s > 0,
          "hullform_heater_on_seconds_total %s after a pass" % heater_s)
    check(writes is not None and writes > 0, "hullform_store_writes_total %s after a pass" % writes)
    return heater_s, writes


def run(cell, browser):
    refreshes_in_browser(cell.build, browser, cell.dir)
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", "sample-plate", "--design", DESIGN, "--thickness-mm", "29")
    cycle, report = wait_iteration_row(cell)
    first = report["iterations"][0]
    web, url = start_web(cell.build, cell.socket)
    try:
        # A few seconds of the page's own clock: the refresh script has replaced the view at
        # least once when the DOM is read.
        r = subprocess.run(browser + ["--virtual-time-budget=3000", "--dump-dom", url],
                           capture_output=True, text=True, timeout=120)
        dom = r.stdout
        check(r.returncode == 0 and "<html" in dom, "chromium --dump-dom failed: %s" % r.stderr[-400:])
        with open(os.path.join(ARTEFACTS, "status-page.html"), "w") as f:
            f.write(dom)
        state = re.search(r'<span id="state">([A-Za-z]+)</span>', dom)
        check(state is not None, "the page shows no state")
        check(state.group(1) in ACTIVE, "the page shows state %s during the cycle" % state.group(1))
        rows = re.findall(r'<tr class="iteration"><td>(\d+)</td><td>([0-9.]+)</td>', dom)
        check(rows, "the page shows no iteration row")
        expected = (str(first["iteration"]), "%.2f" % first["max_mm"])
        check(rows[0] == expected, "the first row shows %s, the report %s" % (rows[0], expected))
        check("sample-plate" in dom, "the page shows no plate")
        check('href="/cycles/%d"' % cycle in dom, "the page links no report of cycle %d" % cycle)
        shot = os.path.join(ARTEFACTS, "status-page.png")
        if os.path.exists(shot):
            os.unlink(shot)
        subprocess.run(browser + ["--window-size=1100,1000", "--virtual-time-budget=2000",
                                  "--screenshot=" + shot, url],
                       capture_output=True, text=True, timeout=120)
        check(os.path.exists(shot) and os.path.getsize(shot) > 1000, "no screenshot at " + shot)
        print("the browser showed state %s, %d iteration row(s) (iteration %s: max %s mm); "
              "screenshot %s" % (state.group(1), len(rows), rows[0][0], rows[0][1], shot))
        heater_s, writes = counters_after_a_pass(cell, url)
        print("/metrics after the head's first pass: heater on %.2f s, %d store writes"
              % (heater_s, writes))
    finally:
        web.terminate()
        web.wait(timeout=10)


profile = tempfile.mkdtemp(prefix="hullform-chromium-", dir=os.environ.get("TMPDIR"))
try:
    browser, why = chromium_command(profile)
    if browser is None:
        print("SKIPPED: " + why)
        sys.exit(SKIP)
    os.makedirs(ARTEFACTS, exist_ok=True)
    harness.main(lambda cell: run(cell, browser), scenario="sample-plate.yaml", time_scale=400)
finally:
    shutil.rmtree(profile, ignore_errors=True)
