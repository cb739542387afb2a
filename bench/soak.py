"""bench/soak: cycles back to back through the real hullformd and `hullform-sim serve`.

One hullformd stays up for the whole run; each cycle gets a fresh simulated cell (a fresh plate,
on the same ports: hullformd's links reconnect as after a plate change) and is reset, start,
one iteration (scan, compare, plan, heat its passes, the closing scan) and Complete. Between
cycles the bench samples hullformd's resident memory and open file descriptors
(/proc/PID/status, /proc/PID/fd) and the bytes its stderr grew by. At the end it stops
hullformd, checks the store (SQLite's integrity check; cycles, iterations and passes against
the simulator's event log) and prints the figures with a verdict:

- RSS and open descriptors: the mean of the last tenth of the cycles against the first tenth,
  drift under 2 % (judged from 20 cycles on; fewer are printed, not judged);
- the store: integrity "ok", every cycle ended, one iteration row per compare, every pass the
  head ran once journalled done once, no pass left unsettled, no job the head never saw;
- log volume: bytes of stderr per cycle, mean and max, the last tenth against the first.

Exit 0 when every judged verdict holds, 1 otherwise, 2 when the cell could not run.
The cell is tests/scenarios/harness.py's (the scenario tests' loopback cell).
Run `build/bench/soak [--cycles N]` (the wrapper the build writes: this script with the build's
programs), or this script with Debian's python3 and `--build DIR`.
"""

import argparse
import json
import os
import platform
import shlex
import sqlite3
import subprocess
import sys
import threading
import time

SOURCE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(SOURCE_DIR, "tests", "scenarios"))
import harness  # noqa: E402

DESIGN = os.path.join(SOURCE_DIR, "data/samples/plate.yaml")
DRIFT_LIMIT = 0.02
JUDGED_FROM_CYCLES = 20


def machine():
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return "%d cores (nproc), %s, Linux %s" % (os.cpu_count() or 0, model, platform.release())


def rss_kib(pid, field="VmRSS"):
    """VmRSS, or its parts RssAnon (the heap and stacks: what a leak grows) and RssFile (the
    program's and libraries' pages read in so far)."""
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def open_fds(pid):
    return len(os.listdir("/proc/%d/fd" % pid))


class Sampler(threading.Thread):
    """hullformd's RSS and descriptors once a second, for the peaks between cycle ends."""

    def __init__(self, pid):
        super().__init__(daemon=True)
        self.pid = pid
        self.peak_rss_kib = 0
        self.peak_fds = 0
        self.stop = threading.Event()

    def run(self):
        while not self.stop.wait(1.0):
            try:
                self.peak_rss_kib = max(self.peak_rss_kib, rss_kib(self.pid))
                self.peak_fds = max(self.peak_fds, open_fds(self.pid))
            except OSError:
                return


def decile_means(values):
    n = max(1, len(values) // 10)
    first = sum(values[:n]) / n
    last = sum(values[-n:]) / n
    return first, last


def drift_line(name, unit, values, judged):
    first, last = decile_means(values)
    drift = (last - first) / first if first else 0.0
    if not judged:
        verdict = "not judged (fewer than %d cycles)" % JUDGED_FROM_CYCLES
        ok = True
    else:
        ok = drift < DRIFT_LIMIT
        verdict = "PASS (< %.0f %%)" % (DRIFT_LIMIT * 100) if ok else \
            "FAIL (>= %.0f %%)" % (DRIFT_LIMIT * 100)
    print("%-22s first tenth %10.1f %s, last tenth %10.1f %s, min %.0f, max %.0f: drift %+.2f %%  %s"
          % (name, first, unit, last, unit, min(values), max(values), drift * 100, verdict))
    return ok


class SoakCell(harness.Cell):
    """The scenario tests' cell with a fresh simulator (a fresh plate) for every cycle, on the
    same ports, so that one hullformd runs them all and its links reconnect as after a night's
    plate change; each simulator run writes its own event log."""

    def __init__(self, build_dir, **kwargs):
        super().__init__(build_dir, **kwargs)
        self.fixed_gantry_port = harness.free_port()
        self.fixed_head_port = harness.free_port()
        self.run_index = 0
        self.events_files = []

    def start_sim(self, plc_script_scenario=None):
        self.run_index += 1
        self.events_file = os.path.join(self.dir, "events-%d.jsonl" % self.run_index)
        self.events_files.append(self.events_file)
        args = [self.sim_bin, "serve", self.scenario, "--time-scale", str(self.time_scale),
                "--events", self.events_file, "--state-dir", self.state_dir,
                "--gantry-port", str(self.fixed_gantry_port),
                "--head-port", str(self.fixed_head_port),
                "--plc", "127.0.0.1:%d" % self.plc_port]
        self.sim_log = open(os.path.join(self.dir, "sim.log"), "a")
        self.sim = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self.sim_log, text=True)
        line = self.sim.stdout.readline()
        harness.check(line, "hullform-sim serve printed no endpoints (see %s/sim.log)" % self.dir)
        endpoints = json.loads(line)
        self.gantry_port = endpoints["gantry"]["port"]
        self.head_port = endpoints["head"]["port"]

    def stop_sim(self):
        self.sim.send_signal(harness.signal.SIGTERM)
        self.sim.wait(timeout=30)
        self.sim.stdout.close()
        self.sim_log.close()
        self.sim = None

    def events(self):
        out = []
        for path in self.events_files:
            self.events_file = path
            out += super().events()
        return out


def run_cycle(cell, index, timeout_s):
    if index > 1:
        cell.start_sim()
    cell.wait_ready(60)
    cell.ctl("reset")
    cell.wait_state("Idle", 60)
    cell.ctl("start", "--plate", "soak-%d" % index, "--design", DESIGN, "--thickness-mm", "29")
    final = cell.wait_state(["Complete", "Aborted", "Held", "Stopped"], timeout_s)
    harness.check(final["state"] == "Complete",
                  "cycle %d ended in %s: %s" % (index, final["state"], json.dumps(final)))
    return final


def end_cycle(cell):
    """The night's next plate: this simulator goes, the next cycle starts another once
    hullformd has seen its links go down (so that no cycle starts on the old links)."""
    cell.stop_sim()
    deadline = time.time() + 30
    while time.time() < deadline:
        links = cell.status()["links"]
        if links["gantry"]["state"] == "down" and links["head"]["state"] == "down":
            return
        time.sleep(0.1)
    raise harness.ScenarioFailed("hullformd still reports its links up 30 s after the "
                                 "simulator stopped")


def wait_reports(cell, cycle_ids, timeout_s=60.0):
    """The worker writes each cycle's page after its iteration files: wait for the last
    (the check of the store then finds it missing if it never comes)."""
    deadline = time.time() + timeout_s
    page = os.path.join(cell.store_dir, "cycles", str(cycle_ids[-1]), "index.html")
    while not os.path.exists(page) and time.time() < deadline:
        time.sleep(0.2)


def check_store(cell, cycles_run, cycle_ids):
    """The store against the simulator's events; returns (ok, lines)."""
    problems = []
    lines = []
    db = sqlite3.connect("file:%s?mode=ro" % os.path.join(cell.store_dir, "hullform.db"),
                         uri=True)
    integrity = db.execute("PRAGMA integrity_check").fetchone()[0]
    lines.append("integrity_check: %s" % integrity)
    if integrity != "ok":
        problems.append("integrity_check: " + integrity)

    cycles = db.execute("SELECT id, ended_unix_s, stop_reason FROM cycles").fetchall()
    open_cycles = [c for c in cycles if c[1] is None]
    stored_ids = sorted(c[0] for c in cycles)
    if stored_ids != sorted(cycle_ids):
        problems.append("cycles in the store %s, cycles run %s" % (stored_ids, sorted(cycle_ids)))
    if open_cycles:
        problems.append("cycles not ended: %s" % [c[0] for c in open_cycles])
    lines.append("cycles: %d stored, %d run, %d not ended" % (len(cycles), cycles_run,
                                                           len(open_cycles)))

    iterations = db.execute("SELECT COUNT(*), COUNT(DISTINCT cycle_id || '/' || number) "
                            "FROM iterations").fetchone()
    folders = 0
    missing_pages = []
    for cid in cycle_ids:
        d = os.path.join(cell.store_dir, "cycles", str(cid))
        folders += len([n for n in os.listdir(d) if n.startswith("iteration-")]) \
            if os.path.isdir(d) else 0
        if not os.path.exists(os.path.join(d, "index.html")):
            missing_pages.append(cid)
    if iterations[0] != folders:
        problems.append("%d iteration rows, %d iteration folders" % (iterations[0], folders))
    if missing_pages:
        problems.append("cycles without a morning report: %s" % missing_pages)
    lines.append("iterations: %d rows, %d folders under cycles/, %d pages"
                 % (iterations[0], folders, len(cycle_ids) - len(missing_pages)))

    store_passes = {}
    for job_id, pass_index, status in db.execute(
            "SELECT job_id, pass_index, status FROM passes"):
        store_passes[(job_id, pass_index)] = status
    journal = {}
    for kind, detail in db.execute(
            "SELECT kind, detail FROM events WHERE kind LIKE 'pass_%'"):
        d = json.loads(detail)
        journal.setdefault((d.get("job_id"), d.get("pass")), []).append(kind)

    started, done, interrupted, uploaded = {}, {}, 0, set()
    for e in cell.events():
        if e.get("device") != "head":
            continue
        key = (e.get("job_id"), e.get("pass"))
        if e["event"] == "pass_started":
            started[key] = started.get(key, 0) + 1
        elif e["event"] == "pass_done":
            done[key] = done.get(key, 0) + 1
        elif e["event"] == "pass_interrupted":
            interrupted += 1
        elif e["event"] == "job_uploaded":
            uploaded.add(e.get("job_id"))

    store_done = {k for k, s in store_passes.items() if s == "done"}
    unsettled = sorted(k for k, s in store_passes.items() if s in ("planned", "commanded",
                                                                     "running"))
    twice = sorted(k for k, n in list(started.items()) + list(done.items()) if n != 1)
    if twice:
        problems.append("passes the head ran or finished more than once: %s" % twice[:10])
    if set(done) != store_done:
        problems.append("passes done by the head but not in the store: %s; in the store but "
                        "not done by the head: %s" % (sorted(set(done) - store_done)[:10],
                                                      sorted(store_done - set(done))[:10]))
    if set(started) != set(store_passes):
        problems.append("passes started by the head %d, journalled %d"
                        % (len(started), len(store_passes)))
    if unsettled:
        problems.append("passes left unsettled: %s" % unsettled[:10])
    bad_journal = sorted(k for k in store_done
                         if journal.get(k, []).count("pass_done") != 1 or
                         journal.get(k, []).count("pass_commanded") != 1)
    if bad_journal:
        problems.append("passes whose journal is not one commanded and one done: %s"
                        % bad_journal[:10])
    jobs = {k[0] for k in store_passes}
    if jobs != uploaded:
        problems.append("jobs journalled %d, uploaded to the head %d" % (len(jobs), len(uploaded)))
    lines.append("passes: %d journalled, %d done in the store; the head: %d started, %d done, "
                 "%d interrupted; jobs: %d journalled, %d uploaded"
                 % (len(store_passes), len(store_done), len(started), len(done), interrupted,
                    len(jobs), len(uploaded)))
    counts = dict(db.execute("SELECT kind, COUNT(*) FROM events GROUP BY kind").fetchall())
    for kind in ("cycle_started", "cycle_ended"):
        if counts.get(kind, 0) != cycles_run:
            problems.append("%d %s events for %d cycles" % (counts.get(kind, 0), kind,
                                                            cycles_run))
    lines.append("events: %s" % ", ".join("%s %d" % kv for kv in sorted(counts.items())))
    db.close()
    return problems, lines


def simulated_heater_on_s(cell):
    """Wall seconds between the head's heater_on and heater_off events (what hullformd's
    heater_on_s estimates from its polls)."""
    total, on_at = 0.0, None
    for e in cell.events():
        if e.get("device") != "head":
            continue
        if e["event"] == "heater_on" and on_at is None:
            on_at = e["wall_s"]
        elif e["event"] == "heater_off" and on_at is not None:
            total += e["wall_s"] - on_at
            on_at = None
    return total


def check_counters(cell, status):
    """hullformd's heater_on_s and store_writes against the store, while it idles: every write
    transaction adds one event row or one iteration row, and a pass journalled running was
    seen with the heater on."""
    problems = []
    db = sqlite3.connect("file:%s?mode=ro" % os.path.join(cell.store_dir, "hullform.db"),
                         uri=True)
    events = db.execute("SELECT COUNT(*) FROM events").fetchone()[0]
    iterations = db.execute("SELECT COUNT(*) FROM iterations").fetchone()[0]
    running = db.execute("SELECT COUNT(*) FROM events WHERE kind = 'pass_running'").fetchone()[0]
    db.close()
    writes = status.get("store_writes")
    heater_on_s = status.get("heater_on_s")
    if writes != events + iterations:
        problems.append("store_writes %s, the store holds %d events and %d iteration rows"
                        % (writes, events, iterations))
    if running > 0 and not (isinstance(heater_on_s, (int, float)) and heater_on_s > 0):
        problems.append("heater_on_s %s although %d passes were seen running"
                        % (heater_on_s, running))
    line = ("hullformd's counters: store_writes %s (store: %d events + %d iteration rows), "
            "heater_on_s %s (wall seconds; %d passes seen running; the simulator's heater_on to "
            "heater_off events: %.1f s)"
            % (writes, events, iterations,
               "%.1f" % heater_on_s if isinstance(heater_on_s, (int, float)) else heater_on_s,
               running, simulated_heater_on_s(cell)))
    return problems, line


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--build", default=os.path.join(SOURCE_DIR, "build"),
                        help="the build folder (hullformd, hullformctl, hullform-sim)")
    parser.add_argument("--cycles", type=int, default=200, help="cycles to run (default 200)")
    parser.add_argument("--time-scale", type=float, default=8000.0,
                        help="simulated seconds per wall second (default 8000)")
    parser.add_argument("--keep", action="store_true", help="keep the run's folder")
    args = parser.parse_args()
    if args.cycles < 1:
        parser.error("--cycles must be at least 1")

    print("bench/soak: %d cycles through hullformd and hullform-sim serve" % args.cycles)
    print("machine: %s" % machine())
    print("command: %s" % os.environ.get("HULLFORM_SOAK_COMMAND",
                                         " ".join(shlex.quote(a) for a in sys.argv)))
    # One iteration a cycle and a tolerance the 0.5 mm scanner noise never meets: every cycle
    # scans, plans, heats its passes and scans again, on a fresh plate (the same every cycle,
    # so that each cycle asks the same work of hullformd).
    cell = SoakCell(args.build, scenario="sample-plate.yaml", time_scale=args.time_scale,
                        max_iterations=1,
                        extra_sets=["cycle.tolerance.max_mm=0.05",
                                    "cycle.tolerance.rms_mm=0.01"],
                        keep=args.keep)
    ok = False
    try:
        cell.start_sim()
        cell.start_daemon()
        cell.wait_ready()
        pid = cell.daemon.pid
        log_path = os.path.join(cell.dir, "hullformd.log")
        print("run folder: %s; hullformd pid %d, time scale %g" % (cell.dir, pid,
                                                                 args.time_scale))
        sampler = Sampler(pid)
        sampler.start()
        rss, anon, file_backed, fds = [], [], [], []
        log_bytes, cycle_s, cycle_ids, passes = [], [], [], []
        log_before = os.path.getsize(log_path)
        started = time.time()
        for i in range(1, args.cycles + 1):
            t0 = time.time()
            final = run_cycle(cell, i, 600)
            cycle_s.append(time.time() - t0)
            cycle_ids.append(final["cycle_id"])
            passes.append(final.get("passes", 0))
            # Sampled once the worker has written the cycle's page (its last work of the
            # cycle), so that every sample is taken at the same quiet point.
            wait_reports(cell, cycle_ids[-1:])
            rss.append(rss_kib(pid))
            anon.append(rss_kib(pid, "RssAnon"))
            file_backed.append(rss_kib(pid, "RssFile"))
            fds.append(open_fds(pid))
            end_cycle(cell)
            size = os.path.getsize(log_path)
            log_bytes.append(size - log_before)
            log_before = size
            if i == 1 or i % 10 == 0 or i == args.cycles:
                print("cycle %4d/%d: %5.1f s, %2d passes, RSS %7d KiB, %3d fds, log %6d B, "
                      "stop: %s" % (i, args.cycles, cycle_s[-1], passes[-1], rss[-1], fds[-1],
                                    log_bytes[-1], final.get("stop_reason")), flush=True)
        wall_s = time.time() - started
        sampler.stop.set()
        wait_reports(cell, cycle_ids)
        status = cell.status()
        counters_problems, counters_line = check_counters(cell, status)
        cell.kill_daemon(harness.signal.SIGTERM)
        cell.daemon = None

        judged = args.cycles >= JUDGED_FROM_CYCLES
        print()
        print("%d cycles in %.0f s (%.1f s a cycle, %d passes in all)"
              % (args.cycles, wall_s, wall_s / args.cycles, sum(passes)))
        print(counters_line)
        verdicts = [drift_line("RSS (cycle ends)", "KiB", rss, judged),
                    drift_line("open descriptors", "fds", fds, judged)]
        print("RSS's parts (not judged): RssAnon first tenth %.0f KiB, last tenth %.0f KiB; "
              "RssFile first tenth %.0f KiB, last tenth %.0f KiB"
              % (decile_means(anon) + decile_means(file_backed)))
        print("peaks between samples: RSS %d KiB, %d fds" % (sampler.peak_rss_kib,
                                                            sampler.peak_fds))
        first, last = decile_means(log_bytes)
        growth_ok = (not judged) or last <= first * (1 + DRIFT_LIMIT) + 512
        print("log per cycle (stderr): mean %.0f B, max %d B, first tenth %.0f B, last tenth "
              "%.0f B  %s" % (sum(log_bytes) / len(log_bytes), max(log_bytes), first, last,
                              ("PASS (not growing)" if growth_ok else "FAIL (growing)")
                              if judged else "not judged (fewer than %d cycles)"
                              % JUDGED_FROM_CYCLES))
        verdicts.append(growth_ok)
        problems, lines = check_store(cell, args.cycles, cycle_ids)
        print("store (%s):" % os.path.join(cell.store_dir, "hullform.db"))
        for line in lines:
            print("  " + line)
        problems += counters_problems
        for p in problems:
            print("  PROBLEM: " + p)
        print("store: %s" % ("PASS (no lost or duplicated record)" if not problems else "FAIL"))
        verdicts.append(not problems)
        ok = all(verdicts)
        print("soak: %s" % ("PASS" if ok else "FAIL"))
    except harness.ScenarioFailed as e:
        print("soak: the cell failed: %s" % e)
        cell.close(False)
        sys.exit(2)
    cell.close(ok)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
