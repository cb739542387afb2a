"""SIGTERM while a pass heats: the heater goes off first (the head's own event), the daemon
exits 0 within 10 s, and the pass is recorded interrupted or done as the head reports it."""
import os
import signal
import sqlite3
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/plate.yaml")


def run(cell):
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", "sample-plate", "--design", DESIGN)
    cell.wait_event(lambda e: e.get("device") == "head" and e["event"] == "heater_on", 120,
                    "heater_on")
    sent = time.time()
    code = cell.kill_daemon(signal.SIGTERM)
    took = time.time() - sent
    check(code == 0, "hullformd exited %d on SIGTERM" % code)
    check(took < 10.0, "hullformd took %.1f s to stop" % took)
    check(cell.heater_off_after(sent), "the heater stayed on after SIGTERM")
    runs = cell.passes_seen()
    db = sqlite3.connect(os.path.join(cell.store_dir, "hullform.db"))
    stored = {(j, p): s for j, p, s in db.execute(
        "SELECT job_id, pass_index, status FROM passes")}
    for key, seen in runs.items():
        want = "done" if seen[-1] == "done" else "interrupted"
        check(stored.get(key) == want, "pass %s: the head %s, the store %s" % (
            key, seen, stored.get(key)))
    check(all(s not in ("commanded", "running") for s in stored.values()),
          "a pass is left unsettled: %s" % stored)
    print("stopped in %.2f s; passes %s" % (took, runs))


harness.main(run, scenario="sample-plate.yaml", time_scale=50)
