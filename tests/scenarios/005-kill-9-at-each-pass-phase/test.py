"""kill -9 of hullformd at each phase of a pass (journalled, commanded, running, done), then a
restart and `hullformctl resume`: the head's heater is off within its watchdog timeout, no pass
runs twice, none is lost (every pass the head ran is in the store as the head reports it), and
the interrupted pass is not reheated: the cycle goes on from a fresh scan.

Usage: test.py BUILD_DIR PHASE
"""
import os
import sqlite3
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/plate.yaml")
WATCHDOG_S = 1.0  # the scenario's head watchdog (watchdog_timeout_ms 1000, wall time)


def stored_passes(cell):
    db = sqlite3.connect(os.path.join(cell.store_dir, "hullform.db"))
    try:
        return {(j, p): (s, f) for j, p, s, f in db.execute(
            "SELECT job_id, pass_index, status, fraction_done FROM passes")}
    finally:
        db.close()


def run_case(cell, phase):
    cell.start_sim()
    cell.start_daemon({"HULLFORMD_KILL_AT": phase})
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", "sample-plate", "--design", DESIGN)
    code = cell.daemon.wait(timeout=240)
    killed_at = time.time()
    check(code == -9, "hullformd was meant to die of SIGKILL at %s, exit %s:\n%s" % (
        phase, code, cell.daemon_tail()))
    # The head, left alone, stops heating on its own watchdog.
    time.sleep(WATCHDOG_S + 1.0)
    heater = [e for e in cell.events() if e.get("device") == "head" and
              e["event"] in ("heater_on", "heater_off")]
    check(not heater or heater[-1]["event"] == "heater_off", "the heater is still on")
    if heater and heater[-1]["wall_s"] > killed_at:
        check(heater[-1]["wall_s"] - killed_at <= WATCHDOG_S + 0.5,
              "the heater went off %.2f s after the kill" % (heater[-1]["wall_s"] - killed_at))
    before = cell.passes_seen()

    cell.start_daemon()
    cell.wait_ready()
    s = cell.wait_state("Stopped", 10)
    check(s["interrupted_cycle"] is not None, "the restarted daemon shows no interrupted cycle")
    # Never heats on its own: nothing started between the restart and the operator's resume.
    time.sleep(1.0)
    check(cell.passes_seen() == before, "the head heated before anyone resumed")
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("resume")
    final = cell.wait_state(["Complete", "Held", "Aborted", "Stopped"], 400)
    check(final["state"] == "Complete", "after resume the cycle ended %s: %s" % (
        final["state"], final["alarms"]))

    runs = cell.passes_seen()
    stored = stored_passes(cell)
    for key, seen in runs.items():
        check(seen.count("started") == 1, "pass %s ran %d times: %s" % (
            key, seen.count("started"), seen))
        want = "done" if seen[-1] == "done" else "interrupted"
        check(key in stored and stored[key][0] == want,
              "pass %s: the head says %s, the store %s" % (key, seen, stored.get(key)))
    check(all(v[0] not in ("commanded", "running") for v in stored.values()),
          "a pass is left unsettled: %s" % stored)
    print("killed at %s; after resume: %d passes ran, all settled as the head reports" % (
        phase, len(runs)))


def main():
    build, phase = sys.argv[1], sys.argv[2]
    sys.argv = [sys.argv[0], build]
    harness.main(lambda cell: run_case(cell, phase), scenario="sample-plate.yaml",
                 time_scale=400)


main()
