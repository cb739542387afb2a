"""hullform-web against a fake hullformd: a Unix socket that answers the control protocol's read
commands with a known status, history and report. Checks the pages, the metrics, the file
serving (and its refusal of paths out of the cycle's folder), that only read commands are
sent, and that a daemon that does not answer gives 503 and a page that says so.

Run with Debian's python3: `web_test.py BUILD_DIR`."""

import http.client
import json
import os
import shutil
import subprocess
import sys
import tempfile

from fake_daemon import FakeDaemon

BUILD = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else "build")
WEB = os.path.join(BUILD, "tools/hullform-web/hullform-web")

failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
        print("FAILED: " + message)


def get(endpoint, path):
    conn = http.client.HTTPConnection(endpoint, timeout=10)
    conn.request("GET", path)
    r = conn.getresponse()
    body = r.read().decode("utf-8", "replace")
    conn.close()
    return r.status, r.getheader("Content-Type", ""), body


def main():
    work = tempfile.mkdtemp(prefix="hullform-web-", dir=os.environ.get("TMPDIR"))
    cycle_dir = os.path.join(work, "store/cycles/3")
    os.makedirs(os.path.join(cycle_dir, "iteration-1"))
    with open(os.path.join(cycle_dir, "iteration-1/index.html"), "w") as f:
        f.write("<p>compare report of iteration 1</p>")
    with open(os.path.join(work, "secret.txt"), "w") as f:
        f.write("outside the store")
    os.symlink(os.path.join(work, "secret.txt"), os.path.join(cycle_dir, "iteration-1/link.txt"))

    status = {
        "state": "Execute", "phase": "heating", "plate_id": "fake-plate", "cycle_id": 3,
        "iteration": 2, "job_id": 7, "pass": 4, "passes": 9, "pass_fraction": 0.5,
        "last_max_mm": 12.5, "last_rms_mm": 3.25, "within_tolerance": False,
        "stop_reason": None, "alarms": ["heartbeat <lost>"], "alarm_word": 2,
        "interrupted_cycle": None, "max_iterations": 5, "heater_on_s": 754.25,
        "store_writes": 61,
        "links": {
            "gantry": {"state": "up", "endpoint": "127.0.0.1:1502", "requests": 120, "good": 117,
                       "timeouts": 2, "transport_errors": 1, "protocol_errors": 0,
                       "device_errors": 0, "reconnects": 1, "latency_p99_ms": 4.5},
            "head": {"state": "down", "endpoint": "127.0.0.1:1503", "requests": 80, "good": 80,
                     "timeouts": 0, "transport_errors": 0, "protocol_errors": 0,
                     "device_errors": 0, "reconnects": 0, "latency_p99_ms": 2.0},
            "plc": {"state": "up", "endpoint": "127.0.0.1:1504", "heartbeat_fresh": True,
                    "clients": 1, "connections": 1, "requests": 400, "exceptions": 3}}}
    history = {"cycles": [
        {"cycle_id": 3, "plate_id": "fake-plate", "design": "d.yaml", "started_unix_s": 10,
         "ended_unix_s": None, "stop_reason": ""},
        {"cycle_id": 2, "plate_id": "p2", "design": "d.yaml", "started_unix_s": 5,
         "ended_unix_s": 9, "stop_reason": "within tolerance"},
        {"cycle_id": 1, "plate_id": "p1", "design": "d.yaml", "started_unix_s": 1,
         "ended_unix_s": 4, "stop_reason": "within tolerance"}]}
    report = {"cycle_id": 3, "plate_id": "fake-plate", "design": "d.yaml", "thickness_mm": 29,
              "started_unix_s": 10, "ended_unix_s": None, "stop_reason": "",
              "artifacts": cycle_dir,
              "iterations": [{"iteration": 1, "max_mm": 31.25, "rms_mm": 9.5,
                              "artifacts": os.path.join(cycle_dir, "iteration-1"),
                              "row": {"within_tolerance": False, "passes": 9,
                                      "heating_min": 12.0, "turn_over": True}}]}
    answers = {"status": lambda a: status, "history": lambda a: history,
               "report": lambda a: report if a.get("cycle") == 3 else None}
    sock = os.path.join(work, "control.sock")
    daemon = FakeDaemon(sock, answers)
    web = subprocess.Popen([WEB, "--socket", sock, "--listen", "127.0.0.1:0"],
                           stdout=subprocess.PIPE, text=True)
    try:
        line = web.stdout.readline()
        endpoint = json.loads(line)["listen"]
        check(endpoint.startswith("127.0.0.1:") and not endpoint.endswith(":0"),
              "listen line names the port picked: " + line)

        code, kind, body = get(endpoint, "/status.json")
        check(code == 200 and kind.startswith("application/json"), "/status.json: %d %s" % (code, kind))
        check(json.loads(body) == status, "/status.json is the daemon's status as is")

        code, _, body = get(endpoint, "/")
        check(code == 200, "/: %d" % code)
        for text in ('<span id="state">Execute</span>', '<span id="phase">heating</span>',
                     "fake-plate", "4 of 9", 'value="0.500"', "12.50 / 3.25",
                     "<td>31.25</td>", "<td>9.50</td>", "heartbeat &lt;lost&gt;",
                     'href="/cycles/3"', "fetch('/status.json'", "setInterval(refresh, 1000)",
                     'class="down">down</td>', "fresh"):
            check(text in body, "/ shows %r" % text)
        check("http://" not in body and "https://" not in body, "/ uses no external asset")

        code, kind, body = get(endpoint, "/metrics")
        check(code == 200 and kind.startswith("text/plain; version=0.0.4"), "/metrics: %d %s" % (code, kind))
        for text in ("# TYPE hullform_state gauge", 'hullform_state{state="Execute"} 1',
                     'hullform_state{state="Idle"} 0', "hullform_daemon_up 1",
                     "hullform_iteration 2", "hullform_pass 4", "hullform_passes 9",
                     "hullform_within_tolerance 0", "hullform_last_max_deviation_mm 12.5",
                     'hullform_link_requests_total{link="gantry"} 120',
                     'hullform_link_errors_total{link="gantry",kind="timeout"} 2',
                     'hullform_link_errors_total{link="plc",kind="exception"} 3',
                     'hullform_link_reconnects_total{link="gantry"} 1',
                     'hullform_link_latency_p99_seconds{link="gantry"} 0.0045',
                     'hullform_link_up{link="head"} 0', "hullform_plc_heartbeat_fresh 1",
                     "# TYPE hullform_heater_on_seconds_total counter",
                     "hullform_heater_on_seconds_total 754.25",
                     "# TYPE hullform_store_writes_total counter",
                     "hullform_store_writes_total 61",
                     'hullform_cycles{stop_reason="within tolerance"} 2',
                     'hullform_cycles{stop_reason="running"} 1'):
            check(text in body.split("\n") or text in body, "/metrics has %r" % text)
        families = [l.split()[2] for l in body.split("\n") if l.startswith("# TYPE")]
        check(len(families) == len(set(families)), "/metrics declares each family once")
        for l in body.split("\n"):
            if l and not l.startswith("#"):
                check(l.startswith("hullform_"), "metric named hullform_...: " + l)

        code, _, body = get(endpoint, "/cycles/3")
        check(code == 200 and "Cycle 3" in body, "/cycles/3: %d" % code)
        check('href="/cycles/3/iteration-1/index.html"' in body, "/cycles/3 links the iteration's files")
        code, kind, body = get(endpoint, "/cycles/3/iteration-1/index.html")
        check(code == 200 and "compare report of iteration 1" in body and kind.startswith("text/html"),
              "an iteration's file is served: %d" % code)
        code, _, body = get(endpoint, "/cycles/3/../../secret.txt")
        check(code == 400 and "outside" not in body, "'..' is refused: %d" % code)
        code, _, body = get(endpoint, "/cycles/3/iteration-1/link.txt")
        check(code == 403 and "outside the store" not in body, "a link out of the folder is refused: %d" % code)
        code, _, _ = get(endpoint, "/cycles/9")
        check(code == 404, "an unknown cycle is 404: %d" % code)
        code, _, body = get(endpoint, "/cycles")
        check(code == 200 and 'href="/cycles/2"' in body, "/cycles lists the history")

        conn = http.client.HTTPConnection(endpoint, timeout=10)
        conn.request("POST", "/status.json", body="{}")
        check(conn.getresponse().status == 405, "POST is refused")
        conn.close()
        check(set(daemon.commands) <= {"status", "history", "report"},
              "only read commands sent: %s" % sorted(set(daemon.commands)))

        daemon.close()
        os.unlink(sock)
        code, _, body = get(endpoint, "/status.json")
        check(code == 503 and "error" in json.loads(body), "/status.json without a daemon: %d" % code)
        code, _, body = get(endpoint, "/")
        check(code == 200 and "hullformd does not answer" in body, "/ says the daemon does not answer")
        code, _, body = get(endpoint, "/metrics")
        check(code == 200 and "hullform_daemon_up 0" in body, "/metrics without a daemon: daemon_up 0")
        check(web.poll() is None, "hullform-web still runs")
    finally:
        web.terminate()
        web.wait(timeout=10)
        shutil.rmtree(work, ignore_errors=True)
    print("PASSED" if not failures else "%d check(s) failed" % len(failures))
    sys.exit(0 if not failures else 1)


main()
