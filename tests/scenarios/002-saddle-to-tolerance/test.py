"""A full overnight cycle on the saddle: reset and start by the operator, scans, compares,
jobs and turn-overs by the crane, until the simulator's plate is within tolerance."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/saddle.yaml")

def within_tolerance_truth(cell, design):
    """The simulator's plate within 10 mm max and 3 mm RMS at some placement (least squares or
    minimax), as the daemon's acceptance says."""
    import json, subprocess
    best = None
    for method in ("point-to-plane", "minimax"):
        r = subprocess.run([cell.hullform_bin, "compare", design,
                            os.path.join(cell.state_dir, "plate.ply"), "--json", "--robust",
                            "none", "--method", method], capture_output=True, text=True,
                           timeout=300)
        out = json.loads(r.stdout)
        figures = (out["max_mm"], out["rms_mm"])
        if best is None or figures[0] < best[0]:
            best = figures
        if figures[0] <= 10.0 and figures[1] <= 3.0:
            return figures
    raise harness.ScenarioFailed("the simulator's plate is not within tolerance: max %.2f mm, "
                                 "RMS %.2f mm" % best)


def run(cell):
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", "saddle", "--design", DESIGN, "--thickness-mm", "25")
    final = cell.wait_state(["Complete", "Aborted", "Held", "Stopped"], 400)
    check(final["state"] == "Complete", "the cycle ended in %s: %s" % (final["state"], final))
    check(final["stop_reason"] == "within tolerance", "stop reason %s" % final["stop_reason"])
    max_mm, rms_mm = within_tolerance_truth(cell, DESIGN)
    runs = cell.passes_seen()
    check(runs, "the head ran no pass")
    for key, seen in runs.items():
        check(seen == ["started", "done"], "pass %s ran %s" % (key, seen))
    check(cell.heater_off_after(0), "the heater is on at the end")
    print("plate within tolerance: max %.2f mm, RMS %.2f mm; %d passes; %d turn-overs" % (
        max_mm, rms_mm, len(runs), cell.sim_state().get("turn_overs", 0)))


harness.main(run, scenario="saddle.yaml", time_scale=400)
