"""hullformd as systemd's Type=notify sees it, through a NOTIFY_SOCKET the test owns:
READY=1 only once the control socket answers, STATUS= lines that follow the state, phase,
plate and pass, WATCHDOG=1 at half of WATCHDOG_USEC, and none while the control loop stalls or
while a link's thread is stuck (the loop still answering then); SIGHUP with a bad cell file
keeps the running configuration (RELOADING=1 then READY=1, the log says why), a good one
applies, a link change mid-cycle waits for Idle; SIGTERM mid-pass sends STOPPING=1, leaves the
heater off (the simulator's events) and exits within the unit's TimeoutStopSec; a bad cell file
at start exits 78.
"""
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

DESIGN = os.path.join(harness.SOURCE_DIR, "data/samples/plate.yaml")
UNIT = os.path.join(harness.SOURCE_DIR, "systemd/hullformd.service")
WATCHDOG_USEC = 1000000
STALL_S = 10.0  # past the 8 s a link thread may stay silent


class NotifySocket:
    """systemd's side of sd_notify: a datagram socket, every message kept with its time."""

    def __init__(self, path):
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(path)
        self.sock.settimeout(0.2)
        self.messages = []  # (monotonic time, {key: value})
        self.lock = threading.Lock()
        self.running = True
        self.thread = threading.Thread(target=self.read, daemon=True)
        self.thread.start()

    def read(self):
        while self.running:
            try:
                data = self.sock.recv(4096)
            except socket.timeout:
                continue
            fields = dict(line.split("=", 1) for line in data.decode().split("\n") if "=" in line)
            with self.lock:
                self.messages.append((time.monotonic(), fields))

    def seen(self, key, since=0.0):
        with self.lock:
            return [(t, f) for t, f in self.messages if key in f and t >= since]

    def wait(self, key, timeout_s, since=0.0, value=None):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for t, f in self.seen(key, since):
                if value is None or re.search(value, f[key]):
                    return t, f
            time.sleep(0.05)
        raise harness.ScenarioFailed("no %s%s from hullformd in %.0f s; seen %s" % (
            key, "" if value is None else " matching " + value, timeout_s, self.messages[-5:]))

    def close(self):
        self.running = False
        self.thread.join()
        self.sock.close()


def stop_timeout_s():
    with open(UNIT) as f:
        m = re.search(r"^TimeoutStopSec=(\d+)s$", f.read(), re.M)
    check(m, "systemd/hullformd.service has no TimeoutStopSec=Ns")
    return float(m.group(1))


def largest_gap(times):
    return max((b - a for a, b in zip(times, times[1:])), default=0.0)


def watchdogs(notify, start, end):
    return [t for t, _ in notify.seen("WATCHDOG") if start <= t <= end]


def check_loop_stall(cell, notify):
    before = watchdogs(notify, 0, time.monotonic())
    check(len(before) >= 3, "only %d WATCHDOG=1 before the stall" % len(before))
    # Unstalled, the watchdog comes at half of WATCHDOG_USEC.
    check(largest_gap(before[1:]) < 0.9 * WATCHDOG_USEC / 1e6,
          "WATCHDOG=1 gaps of %.2f s before any stall" % largest_gap(before[1:]))
    sent = time.monotonic()
    cell.daemon.send_signal(signal.SIGUSR1)
    notify.wait("WATCHDOG", STALL_S + 5, since=sent + STALL_S)
    gap = largest_gap(watchdogs(notify, sent - 1, time.monotonic()))
    check(gap >= STALL_S - 1, "WATCHDOG=1 went on while the control loop stalled (gap %.1f s)" % gap)
    print("control loop stalled %.0f s: no WATCHDOG for %.1f s, then again" % (STALL_S, gap))


def check_link_stall(cell, notify):
    sent = time.monotonic()
    cell.daemon.send_signal(signal.SIGUSR2)
    t_sick, f = notify.wait("STATUS", STALL_S, since=sent, value="unhealthy")
    check("head" in f["STATUS"], "the unhealthy status names no link: " + f["STATUS"])
    # The loop itself still ticks and answers: only the watchdog is withheld.
    answered = cell.status()["state"]
    t_well, _ = notify.wait("STATUS", STALL_S, since=t_sick, value="^((?!unhealthy).)*$")
    # The datagrams in the order they came: none a WATCHDOG from sick to well again.
    with notify.lock:
        between = [m for t, m in notify.messages if t_sick <= t <= t_well]
    sick_then = [m for m in between if "STATUS" in m]
    late = [m for m in between if "WATCHDOG" in m]
    check(not late, "WATCHDOG=1 while the head's link thread was stuck: %s" % late)
    check(len(sick_then) >= 2 and t_well - t_sick > 1.0,
          "the stall was seen for %.1f s only" % (t_well - t_sick))
    notify.wait("WATCHDOG", 5, since=t_well)
    log = cell.daemon_tail(200)
    check("health check failed: head's link thread" in log, "the log says nothing of the stall")
    check("health checks pass again" in log, "the log does not say the health came back")
    print("head's link thread stuck: %s; status answered (%s); no WATCHDOG for %.1f s" % (
        f["STATUS"], answered, t_well - t_sick))


def log_lines(cell):
    with open(os.path.join(cell.dir, "hullformd.log")) as f:
        return f.read().splitlines()


def check_outage(cell, notify):
    """The whole simulated cell frozen for a while: each link writes one line down and one
    back with the count of failed polls, and the watchdog goes on (the daemon is healthy)."""
    before = len(log_lines(cell))
    os.kill(cell.sim.pid, signal.SIGSTOP)
    frozen = time.monotonic()
    time.sleep(5.0)
    os.kill(cell.sim.pid, signal.SIGCONT)
    thawed = time.monotonic()
    cell.wait_ready(30)
    time.sleep(0.5)
    lines = log_lines(cell)[before:]
    for device in ("gantry", "head"):
        lost = [l for l in lines if " %s lost: " % device in l]
        back = [re.search(r" %s live at .* \((\d+) polls failed before\)" % device, l)
                for l in lines]
        back = [m for m in back if m]
        check(len(lost) == 1 and len(back) == 1,
              "%s: %d lost and %d live lines for one outage:\n%s" % (
                  device, len(lost), len(back), "\n".join(lines)))
        check(int(back[0].group(1)) >= 6, "%s came back after %s failed polls only" % (
            device, back[0].group(1)))
    check(len(lines) <= 12, "%d log lines for a 5 s outage:\n%s" % (len(lines), "\n".join(lines)))
    kept = watchdogs(notify, frozen + 1, thawed)
    check(len(kept) >= 4, "the watchdog stopped in a device outage (%d)" % len(kept))
    print("5 s outage: %d log lines, WATCHDOG=1 kept (%d)" % (len(lines), len(kept)))


def sighup(cell, notify, text):
    with open(os.path.join(cell.dir, "cell.yaml"), "w") as f:
        f.write(text)
    sent = time.monotonic()
    cell.daemon.send_signal(signal.SIGHUP)
    notify.wait("RELOADING", 10, since=sent)
    notify.wait("READY", 10, since=sent)


def check_reload(cell, notify, good):
    # A bad file (a negative tolerance) with another budget: neither applies.
    bad = good.replace("max_iterations: %d" % cell.max_iterations, "max_iterations: 3") \
              .replace("max_mm: 10,", "max_mm: -1,")
    check(bad != good, "the cell file has no tolerance / budget to change")
    sighup(cell, notify, bad)
    s = cell.status()
    check(s["max_iterations"] == cell.max_iterations,
          "a bad cell file changed the budget to %s" % s["max_iterations"])
    check("the running configuration stays" in cell.daemon_tail(50),
          "the log does not say why the reload was refused:\n" + cell.daemon_tail(10))
    # The same change in a good file applies at once.
    sighup(cell, notify, good.replace("max_iterations: %d" % cell.max_iterations,
                                      "max_iterations: 4"))
    check(cell.status()["max_iterations"] == 4, "a good reload did not apply the budget")
    # A link change in Stopped applies at once: the head's link is opened again and comes up.
    head = good.index("  head:")
    sighup(cell, notify, good[:head] + good[head:].replace("response_timeout_ms: 300}",
                                                            "response_timeout_ms: 350}", 1))
    check("reload: head now at" in cell.daemon_tail(20),
          "a link change in Stopped did not apply:\n" + cell.daemon_tail(10))
    check("reload: gantry" not in cell.daemon_tail(20), "an unchanged link was opened again")
    cell.wait_ready(20)
    print("SIGHUP: bad file kept the old config, good file applied max_iterations 4 and the "
          "head's link")


def run_cycle_and_sigterm(cell, notify, good):
    cell.ctl("reset")
    cell.wait_state("Idle", 30)
    notify.wait("STATUS", 10, value="^Idle")
    cell.ctl("start", "--plate", "sample-plate", "--design", DESIGN)
    cell.wait_event(lambda e: e.get("device") == "head" and e["event"] == "heater_on", 180,
                    "heater_on")
    _, f = notify.wait("STATUS", 10, value=r"^Execute heating plate=sample-plate .*pass \d+/\d+")
    print("STATUS=" + f["STATUS"])
    # A link change mid-cycle waits for Stopped or Idle.
    sighup(cell, notify, good.replace("response_timeout_ms: 300}", "response_timeout_ms: 400}", 1))
    check("wait for Stopped or Idle" in cell.daemon_tail(20),
          "a link change mid-cycle did not wait:\n" + cell.daemon_tail(10))
    notify.wait("STATUS", 5, value="reload-waits")
    limit_s = stop_timeout_s()
    sent = time.monotonic()
    wall = time.time()
    cell.daemon.send_signal(signal.SIGTERM)
    code = cell.daemon.wait(timeout=limit_s + 5)
    took = time.monotonic() - sent
    notify.wait("STOPPING", 1, since=sent)
    check(code == 0, "hullformd exited %d on SIGTERM" % code)
    check(took < limit_s, "hullformd took %.1f s to stop (TimeoutStopSec %.0f s)" % (took, limit_s))
    check(cell.heater_off_after(wall), "the heater stayed on after SIGTERM")
    print("SIGTERM mid-pass: exit 0 in %.2f s (TimeoutStopSec %.0f s), heater off" % (took,
                                                                                     limit_s))


def check_bad_config_exit(cell):
    bad = os.path.join(cell.dir, "bad.yaml")
    with open(bad, "w") as f:
        f.write("cell: {name: bad}\ndevices: {}\ncycle: {max_iterations: 0}\n")
    r = subprocess.run([cell.daemon_bin, "--config", bad], capture_output=True, text=True,
                       timeout=20)
    check(r.returncode == 78, "a bad cell file at start exited %d, not 78 (EX_CONFIG): %s" % (
        r.returncode, r.stderr.strip()))
    print("bad cell file at start: exit 78: " + r.stderr.strip().splitlines()[-1])


def run(cell):
    check_bad_config_exit(cell)
    notify = NotifySocket(os.path.join(cell.dir, "notify.sock"))
    try:
        cell.start_sim()
        started = time.monotonic()
        cell.start_daemon(env_extra={"NOTIFY_SOCKET": notify.path,
                                     "WATCHDOG_USEC": str(WATCHDOG_USEC),
                                     "HULLFORMD_STALL_S": str(STALL_S)},
                          env_unset=("WATCHDOG_PID", "JOURNAL_STREAM", "INVOCATION_ID"))
        ready_at, ready = notify.wait("READY", 10, since=started)
        # READY=1 came with its status line, and the control socket answers from then on.
        check(ready.get("STATUS", "").startswith(cell.status()["state"]),
              "READY=1 came with status %r" % ready.get("STATUS"))
        cell.wait_ready()
        notify.wait("STATUS", 10, since=ready_at, value="gantry=up head=up plc=up")
        time.sleep(2.5)
        check_loop_stall(cell, notify)
        check_link_stall(cell, notify)
        with open(os.path.join(cell.dir, "cell.yaml")) as f:
            good = f.read()
        check_reload(cell, notify, good)
        check_outage(cell, notify)
        run_cycle_and_sigterm(cell, notify, good)
        print("%d notify messages" % len(notify.messages))
    finally:
        notify.close()


harness.main(run, scenario="sample-plate.yaml", time_scale=50)
