"""With cycle.hold_on_ambiguous_compare on, a compare that a second placement fits about as
well (the developed plate as delivered is nearly flat, so its first scan is one) holds the cycle
before any heating, with the alarm that asks the operator to confirm the placement; the head
never turns its heater on."""
import os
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
    final = cell.wait_state(["Held", "Complete", "Aborted", "Stopped"], 120)
    check(final["state"] == "Held", "the ambiguous compare did not hold the cycle: %s" % final)
    check(any(a.startswith("compare ambiguous") for a in final["alarms"]),
          "no ambiguous-compare alarm: %s" % final["alarms"])
    time.sleep(0.5)
    heats = [e for e in cell.events() if e.get("device") == "head" and e["event"] == "heater_on"]
    check(not heats, "the head heated after an ambiguous compare: %s" % heats)
    cell.ctl("stop")
    cell.wait_state("Stopped", 30)


harness.main(run, scenario="sample-plate.yaml", time_scale=200,
             extra_sets=["cycle.hold_on_ambiguous_compare=true"])
