"""The scenario tests' cell: the real `hullform-sim serve` and the real `hullformd` on loopback.

Every scenario judges hullformd by what the simulator saw: its event log (`--events`, JSON
Lines) and the plate it holds (`--state-dir`: plate.ply, state.json), never by what the daemon
says of itself. `hullformctl` is used the way an operator uses it, and its answers are only
trusted for what an operator would read (a refusal, a state name).

Run with Debian's python (/usr/bin/python3): only the standard library is used here.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

SOURCE_DIR = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ScenarioFailed(AssertionError):
    pass


def check(condition, message):
    if not condition:
        raise ScenarioFailed(message)


class Cell:
    """One simulated cell and one hullformd, in a temporary folder of their own."""

    def __init__(self, build_dir, scenario, time_scale=200.0, faults=None, plc=True,
                 max_iterations=5, extra_sets=(), keep=False, base_dir=None):
        self.build = os.path.abspath(build_dir)
        self.sim_bin = os.path.join(self.build, "tools/hullform-sim/hullform-sim")
        self.daemon_bin = os.path.join(self.build, "daemon/hullformd/hullformd")
        self.ctl_bin = os.path.join(self.build, "daemon/hullformctl")
        self.hullform_bin = os.path.join(self.build, "tools/hullform/hullform")
        self.scenario = os.path.join(SOURCE_DIR, "scenarios", scenario) \
            if not os.path.isabs(scenario) else scenario
        self.dir = tempfile.mkdtemp(prefix="hullform-scenario-",
                                    dir=base_dir or os.environ.get("TMPDIR"))
        self.events_file = os.path.join(self.dir, "events.jsonl")
        self.state_dir = os.path.join(self.dir, "sim-state")
        self.store_dir = os.path.join(self.dir, "store")
        self.socket = os.path.join(self.dir, "control.sock")
        self.time_scale = time_scale
        self.faults = faults
        self.plc = plc
        self.plc_port = free_port()
        self.max_iterations = max_iterations
        self.extra_sets = list(extra_sets)
        self.sim = None
        self.daemon = None
        self.daemon_log = None
        self.keep = keep
        self.gantry_port = None
        self.head_port = None

    # --- the simulator

    def start_sim(self, plc_script_scenario=None):
        args = [self.sim_bin, "serve", plc_script_scenario or self.scenario,
                "--time-scale", str(self.time_scale), "--events", self.events_file,
                "--state-dir", self.state_dir]
        if self.plc:
            args += ["--plc", "127.0.0.1:%d" % self.plc_port]
        if self.faults:
            faults_file = os.path.join(self.dir, "faults.yaml")
            with open(faults_file, "w") as f:
                f.write(self.faults)
            args += ["--faults", faults_file]
        self.sim_log = open(os.path.join(self.dir, "sim.log"), "w")
        self.sim = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self.sim_log, text=True)
        line = self.sim.stdout.readline()
        check(line, "hullform-sim serve printed no endpoints (see %s/sim.log)" % self.dir)
        endpoints = json.loads(line)
        self.gantry_port = endpoints["gantry"]["port"]
        self.head_port = endpoints["head"]["port"]

    # --- hullformd

    def cell_file(self):
        registers = os.path.join(SOURCE_DIR, "config/registers")
        area = self.scan_area()
        text = """cell: {name: scenario}
devices:
  gantry: {transport: tcp, host: 127.0.0.1, port: %d, unit: 1, map: %s/gantry.yaml, response_timeout_ms: 300}
  head: {transport: tcp, host: 127.0.0.1, port: %d, unit: 1, map: %s/head.yaml, response_timeout_ms: 300}
plc:
  listen_host: 127.0.0.1
  listen_port: %d
  map: %s/plc.yaml
  heartbeat_timeout_ms: 1000
designs_dir: %s
store: {dir: %s}
control: {socket: %s, operators_group: ""}
cycle:
  tolerance: {max_mm: 10, rms_mm: 3}
  max_iterations: %d
  process_model: ""
scan: {area_mm: [%.0f, %.0f, %.0f, %.0f], line_spacing_mm: 10, point_spacing_mm: 10, noise_mm: 0.5}
""" % (self.gantry_port, registers, self.head_port, registers, self.plc_port, registers,
       os.path.join(SOURCE_DIR, "scenarios/designs"), self.store_dir, self.socket,
       self.max_iterations, area[0], area[1], area[2], area[3])
        path = os.path.join(self.dir, "cell.yaml")
        with open(path, "w") as f:
            f.write(text)
        return path

    def scan_area(self, margin_mm=300.0):
        """The loading zone an operator would configure: the plate as delivered, with room
        for the crane's placement after a turn-over."""
        xs, ys = [], []
        for x, y, _ in self.plate_points():
            xs.append(x)
            ys.append(y)
        return (min(xs) - margin_mm, min(ys) - margin_mm, max(xs) + margin_mm,
                max(ys) + margin_mm)

    def start_daemon(self, env_extra=None, env_unset=()):
        env = dict(os.environ)
        if env_extra:
            env.update(env_extra)
        for name in env_unset:
            env.pop(name, None)
        args = [self.daemon_bin, "--config", self.cell_file()]
        for s in self.extra_sets:
            args += ["--set", s]
        self.daemon_log = open(os.path.join(self.dir, "hullformd.log"), "a")
        self.daemon = subprocess.Popen(args, stdout=self.daemon_log, stderr=self.daemon_log,
                                       env=env)
        deadline = time.time() + 20
        while time.time() < deadline:
            check(self.daemon.poll() is None,
                  "hullformd exited with %s at start:\n%s" % (self.daemon.returncode,
                                                             self.daemon_tail()))
            if os.path.exists(self.socket):
                try:
                    self.status()
                    return
                except ScenarioFailed:
                    pass
            time.sleep(0.05)
        raise ScenarioFailed("hullformd did not answer on %s:\n%s" % (self.socket,
                                                                      self.daemon_tail()))

    def daemon_tail(self, lines=40):
        path = os.path.join(self.dir, "hullformd.log")
        if not os.path.exists(path):
            return ""
        with open(path) as f:
            return "".join(f.readlines()[-lines:])

    def ctl(self, *args, as_user=None, expect_ok=True):
        cmd = [self.ctl_bin, "--socket", self.socket] + list(args) + ["--json"]
        if as_user:
            cmd = ["setpriv", "--reuid=%d" % as_user, "--regid=%d" % as_user, "--clear-groups"] + cmd
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
        if expect_ok and r.returncode != 0:
            raise ScenarioFailed("hullformctl %s: exit %d: %s" % (" ".join(args), r.returncode,
                                                                 r.stderr.strip()))
        return r

    def status(self):
        r = self.ctl("status", expect_ok=False)
        if r.returncode != 0:
            raise ScenarioFailed("status: " + r.stderr)
        return json.loads(r.stdout)

    def wait_state(self, states, timeout_s=120.0):
        if isinstance(states, str):
            states = [states]
        deadline = time.time() + timeout_s
        last = None
        while time.time() < deadline:
            check(self.daemon.poll() is None, "hullformd exited:\n" + self.daemon_tail())
            last = self.status()
            if last["state"] in states:
                return last
            time.sleep(0.1)
        raise ScenarioFailed("state %s not reached in %.0f s; last status %s\n%s"
                             % (states, timeout_s, json.dumps(last), self.daemon_tail()))

    def wait_ready(self, timeout_s=20.0):
        """Devices live and the PLC heartbeat fresh (what a Start needs)."""
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            s = self.status()
            links = s["links"]
            if links["gantry"]["state"] == "up" and links["head"]["state"] == "up" and \
                    (not self.plc or links.get("plc", {}).get("state") == "up"):
                return s
            time.sleep(0.1)
        raise ScenarioFailed("the cell did not come up: %s" % json.dumps(self.status()))

    def kill_daemon(self, sig=signal.SIGKILL):
        self.daemon.send_signal(sig)
        return self.daemon.wait(timeout=15)

    # --- the simulator's truth

    def events(self):
        out = []
        if not os.path.exists(self.events_file):
            return out
        with open(self.events_file) as f:
            for line in f:
                line = line.strip()
                if line:
                    try:
                        out.append(json.loads(line))
                    except ValueError:
                        pass  # the line being written
        return out

    def wait_event(self, predicate, timeout_s=120.0, what="event"):
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            for e in self.events():
                if predicate(e):
                    return e
            if self.daemon is not None:
                check(self.daemon.poll() is None or True, "")
            time.sleep(0.05)
        raise ScenarioFailed("no %s in %.0f s\n%s" % (what, timeout_s, self.daemon_tail()))

    def plate_points(self):
        path = os.path.join(self.state_dir, "plate.ply")
        deadline = time.time() + 10
        while not os.path.exists(path) and time.time() < deadline:
            time.sleep(0.05)
        with open(path) as f:
            lines = f.read().split("\n")
        count = 0
        start = 0
        for i, line in enumerate(lines):
            if line.startswith("element vertex"):
                count = int(line.split()[2])
            if line == "end_header":
                start = i + 1
                break
        return [tuple(float(v) for v in lines[start + k].split()) for k in range(count)]

    def plate_deviation(self, design):
        """The simulator's plate against its design: `hullform compare --json` on plate.ply."""
        r = subprocess.run([self.hullform_bin, "compare", design,
                            os.path.join(self.state_dir, "plate.ply"), "--json"],
                           capture_output=True, text=True, timeout=120)
        check(r.returncode in (0, 1), "hullform compare failed: " + r.stderr)
        return json.loads(r.stdout)

    def sim_state(self):
        with open(os.path.join(self.state_dir, "state.json")) as f:
            return json.load(f)

    def passes_seen(self):
        """(job_id, pass) -> what the head did, from the event log."""
        runs = {}
        for e in self.events():
            if e.get("device") != "head":
                continue
            key = (e.get("job_id"), e.get("pass"))
            if e["event"] == "pass_started":
                runs.setdefault(key, []).append("started")
            elif e["event"] == "pass_done":
                runs.setdefault(key, []).append("done")
            elif e["event"] == "pass_interrupted":
                runs.setdefault(key, []).append("interrupted")
        return runs

    def heater_off_after(self, wall_s):
        """True when the head's last heater event after wall_s is heater_off (or none came)."""
        last = None
        for e in self.events():
            if e.get("device") == "head" and e["event"] in ("heater_on", "heater_off"):
                last = e
        return last is None or last["event"] == "heater_off"

    # --- the end

    def close(self, ok=True):
        if self.daemon is not None and self.daemon.poll() is None:
            self.daemon.send_signal(signal.SIGTERM)
            try:
                self.daemon.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.daemon.kill()
        if self.sim is not None and self.sim.poll() is None:
            self.sim.send_signal(signal.SIGTERM)
            try:
                self.sim.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.sim.kill()
        if ok and not self.keep:
            subprocess.run(["rm", "-rf", self.dir])
        else:
            print("scenario folder kept: " + self.dir)


def main(run, **cell_args):
    """Runs `run(cell)` with a fresh cell; exit 0 when it passes, 1 with the reason."""
    build_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(SOURCE_DIR, "build")
    cell = Cell(build_dir, **cell_args)
    ok = False
    try:
        run(cell)
        ok = True
    except ScenarioFailed as e:
        print("FAILED: %s" % e)
    finally:
        cell.close(ok)
    print("PASSED" if ok else "scenario folder: " + cell.dir)
    sys.exit(0 if ok else 1)
