"""Every fault action of the simulator, injected at each phase of the cycle it can meet: the
cell ends in a safe state (the head's heater off, as the head reports it), with the alarm the
fault calls for, and the cycle goes on or stops as the rules say.

Usage: test.py BUILD_DIR ACTION PHASE   (one case a run, so ctest runs them in parallel)
"""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/plate.yaml")

# Where each phase begins, as the simulator's event log shows it.
PHASE_EVENTS = {
    "scanning": "{event: scan_started}",
    "comparing": "{event: scan_done}",
    "planning": "{event: command, name: begin}",
    "heating": "{event: pass_started}",
    "turning-over": "{event: turn_over_started}",
}
# What each action does to the device it hits, and the parameters it takes.
ACTIONS = {
    "drop_connection": "",
    "freeze": ", for_s: 3",
    "delay_replies": ", ms: 150, for_s: 3",
    "exception": ", code: 4, for_s: 3",
    "corrupt_transaction_id": ", count: 3",
    "alarm": ", code: 3",
    "estop": ", for_s: 1",
    "power_cycle": "",
    "move_plate": ", dx_mm: 40, dy_mm: -25, yaw_deg: 2",
}
# The outcome the rules call for: the cycle rides through a fault its links absorb; a device
# that stops answering for longer than a heartbeat, or an alarm, holds it; an e-stop aborts it.
RIDES_THROUGH = {"drop_connection", "delay_replies", "corrupt_transaction_id", "move_plate"}
ABORTS = {"estop"}
# Faults whose outcome depends on what the device is doing when the fault lands, where holding
# and riding through are both right, and each is judged:
# - while a job is uploaded (planning), a cut link or a corrupted reply may end the upload: the
#   cycle is held for the operator with nothing heated, or the upload's retries carry it;
# - a gantry frozen or power-cycled at its scan's end (comparing) either meets the reading of the
#   scan's last pages (their re-reads absorb a short freeze; a power cycle loses the scan: held)
#   or an idle gantry, which comes back as it was;
# - a head power-cycled during a turn-over is idle: it comes back clean, with no job to lose, and
#   the next job is uploaded whole.
MAY_HOLD = {("planning", "drop_connection"), ("planning", "corrupt_transaction_id"),
            ("comparing", "freeze"), ("comparing", "power_cycle"),
            ("turning-over", "power_cycle")}


def device_for(action, phase):
    if action == "move_plate":
        return "crane"
    return "gantry" if phase in ("scanning", "comparing") else "head"


def run_case(cell, action, phase):
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", "sample-plate", "--design", DESIGN)
    fired = cell.wait_event(lambda e: e.get("event") == "fault", 240, "the fault")
    if action in RIDES_THROUGH and (phase, action) not in MAY_HOLD:
        # The cycle goes on: the next scan after the fault is taken and compared.
        cell.wait_event(lambda e: e.get("event") == "scan_done" and e["wall_s"] > fired["wall_s"],
                        240, "a scan after the fault")
        s = cell.status()
        check(s["state"] in ("Execute", "Completing", "Complete"),
              "the cycle did not ride through %s: %s %s" % (action, s["state"], s["alarms"]))
        return
    want = ["Aborted"] if action in ABORTS else ["Held", "Aborted"]
    if (phase, action) in MAY_HOLD:
        deadline = time.time() + 240
        while time.time() < deadline:
            if any(e.get("event") == "scan_done" and e["wall_s"] > fired["wall_s"]
                   for e in cell.events()):
                return  # rode through
            if cell.status()["state"] in ("Held", "Aborted"):
                break
            time.sleep(0.1)
    final = cell.wait_state(want + ["Complete", "Stopped"], 60)
    if final["state"] == "Complete":
        # The fault came too late to matter (the cycle had ended): nothing to judge.
        return
    check(final["state"] in want, "%s at %s ended in %s, not %s" % (action, phase,
                                                                    final["state"], want))
    check(final["alarms"], "%s at %s: no alarm latched" % (action, phase))
    time.sleep(1.5)  # past the head's watchdog
    check(cell.heater_off_after(0), "%s at %s: the heater is on in a safe state" % (action, phase))
    print("%s at %s: %s, alarms %s" % (action, phase, final["state"], final["alarms"]))
    if final["state"] == "Held":
        # The operator's decision: unhold after the cause is gone: the cycle goes on with a rescan.
        time.sleep(2.0)
        cell.ctl("unhold")
        held_at = time.time()
        cell.wait_event(lambda e: e.get("event") == "scan_done" and e["wall_s"] > held_at, 240,
                        "a rescan after unhold")
    cell.ctl("stop") if cell.status()["state"] in ("Execute", "Held") else None


def main():
    build, action, phase = sys.argv[1], sys.argv[2], sys.argv[3]
    faults = "- {at: %s, device: %s, action: %s%s}\n" % (
        PHASE_EVENTS[phase], device_for(action, phase), action, ACTIONS[action])
    sys.argv = [sys.argv[0], build]
    harness.main(lambda cell: run_case(cell, action, phase), scenario="sample-plate.yaml",
                 time_scale=200, faults=faults)


main()
