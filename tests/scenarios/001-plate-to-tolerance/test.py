"""A full overnight cycle on one shipped plate: reset and start by the operator, scans, compares,
jobs and turn-overs by the crane, until the simulator's plate is within tolerance, and the
morning report written.

Usage: test.py BUILD_DIR PLATE   (PLATE: sample-plate or saddle; one plate a run, so ctest runs
them in parallel)
"""
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

# Each plate: its design, its thickness and the simulator's scenario that loads it.
PLATES = {
    "sample-plate": ("data/samples/plate.yaml", 29, "sample-plate.yaml"),
    "saddle": ("data/samples/saddle.yaml", 25, "saddle.yaml"),
}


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


def check_morning_report(cell):
    """The cycle's page beside its iteration folders, named by `hullformctl report`: the stop
    reason, a Table 1 row and a compare report link per iteration folder, a link to each job."""
    import glob
    import json
    cycles = json.loads(cell.ctl("history").stdout)["cycles"]
    check(cycles, "no cycle in the history")
    cycle_id = cycles[0]["cycle_id"]
    page = os.path.join(cell.store_dir, "cycles", str(cycle_id), "index.html")
    deadline = time.time() + 30  # the worker writes the page after the last iteration's files
    while not os.path.exists(page) and time.time() < deadline:
        time.sleep(0.2)
    check(os.path.exists(page), "no morning report at %s" % page)
    report = json.loads(cell.ctl("report", str(cycle_id)).stdout)
    check(report.get("report_page") == page, "report_page %r, expected %r" % (
        report.get("report_page"), page))
    text = subprocess.run([cell.ctl_bin, "--socket", cell.socket, "report", str(cycle_id)],
                          capture_output=True, text=True, timeout=30).stdout
    check("report_page: " + page in text, "hullformctl report does not print the page:\n" + text)
    with open(page) as f:
        html = f.read()
    check("within tolerance" in html, "the morning report does not name the stop reason")
    folders = sorted(glob.glob(os.path.join(os.path.dirname(page), "iteration-*")))
    check(folders, "no iteration folder")
    for folder in folders:
        name = os.path.basename(folder)
        check('href="%s/index.html"' % name in html, "no link to %s's compare report" % name)
        if os.path.exists(os.path.join(folder, "job.json")):
            check('href="%s/job.json"' % name in html, "no link to %s's job" % name)
    check(html.count('<tr><td>') >= len(folders), "fewer table rows than iterations")
    print("morning report: %s (%d iterations)" % (page, len(folders)))


def run(cell, plate):
    design_file, thickness_mm, _ = PLATES[plate]
    design = os.path.join(harness.SOURCE_DIR, design_file)
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    cell.ctl("start", "--plate", plate, "--design", design, "--thickness-mm", str(thickness_mm))
    final = cell.wait_state(["Complete", "Aborted", "Held", "Stopped"], 400)
    check(final["state"] == "Complete", "the cycle ended in %s: %s" % (final["state"], final))
    check(final["stop_reason"] == "within tolerance", "stop reason %s" % final["stop_reason"])
    max_mm, rms_mm = within_tolerance_truth(cell, design)
    runs = cell.passes_seen()
    check(runs, "the head ran no pass")
    for key, seen in runs.items():
        check(seen == ["started", "done"], "pass %s ran %s" % (key, seen))
    check(cell.heater_off_after(0), "the heater is on at the end")
    check_morning_report(cell)
    print("plate within tolerance: max %.2f mm, RMS %.2f mm; %d passes; %d turn-overs" % (
        max_mm, rms_mm, len(runs), cell.sim_state().get("turn_overs", 0)))


def main():
    build, plate = sys.argv[1], sys.argv[2]
    sys.argv = [sys.argv[0], build]
    harness.main(lambda cell: run(cell, plate), scenario=PLATES[plate][2], time_scale=400)


main()
