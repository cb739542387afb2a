"""hullformd started for real by systemd as a transient Type=notify unit (systemd-run, with the
unit's watchdog, stop timeout and kill mode): the start job completes only on READY=1, the
unit runs with a status line, answers on its control socket, survives a reload and stops
cleanly. Skipped (exit 77) with the reason where systemd is not PID 1 or the test is not root.
"""
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

SKIP = 77


def why_not():
    if not os.path.isdir("/run/systemd/system"):
        with open("/proc/1/comm") as f:
            return "systemd is not PID 1 here (PID 1 is %s)" % f.read().strip()
    if os.getuid() != 0:
        return "systemd-run of a system unit needs root"
    return None


def show(unit, *props):
    r = subprocess.run(["systemctl", "show", unit] + ["--property=" + p for p in props],
                       capture_output=True, text=True, timeout=30)
    return dict(line.split("=", 1) for line in r.stdout.splitlines() if "=" in line)


def run(cell):
    cell.start_sim()
    unit = "hullformd-test-%d" % os.getpid()
    properties = ["Type=notify", "NotifyAccess=main", "WatchdogSec=30s", "TimeoutStopSec=15s",
                  "TimeoutStartSec=30s", "KillMode=mixed", "NoNewPrivileges=yes",
                  "ProtectSystem=strict", "ReadWritePaths=" + cell.dir, "LimitNOFILE=1024"]
    cmd = ["systemd-run", "--unit", unit, "--quiet"]
    for p in properties:
        cmd += ["--property", p]
    cmd += [cell.daemon_bin, "--config", cell.cell_file()]
    try:
        # For Type=notify the start job, and systemd-run with it, ends on READY=1.
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        check(r.returncode == 0, "systemd-run: exit %d: %s" % (r.returncode, r.stderr.strip()))
        state = show(unit, "ActiveState", "SubState", "StatusText", "MainPID")
        check(state.get("ActiveState") == "active" and state.get("SubState") == "running",
              "the unit is %s" % state)
        s = cell.status()
        check(state.get("StatusText", "").split(" ")[0] in (s["state"], "Stopped", "Idle"),
              "StatusText %r against the state %s" % (state.get("StatusText"), s["state"]))
        pid = int(state["MainPID"])
        r = subprocess.run(["systemctl", "reload", unit], capture_output=True, text=True,
                           timeout=30)
        check(r.returncode == 0, "systemctl reload: " + r.stderr.strip())
        check(show(unit, "ActiveState")["ActiveState"] == "active", "the unit died on reload")
        started = time.time()
        r = subprocess.run(["systemctl", "stop", unit], capture_output=True, text=True,
                           timeout=30)
        check(r.returncode == 0, "systemctl stop: " + r.stderr.strip())
        check(not os.path.exists("/proc/%d" % pid), "hullformd still runs after the stop")
        print("unit %s reached READY (%s), reloaded, stopped in %.1f s" % (
            unit, state.get("StatusText"), time.time() - started))
    finally:
        subprocess.run(["systemctl", "stop", unit], capture_output=True, timeout=30)
        subprocess.run(["systemctl", "reset-failed", unit], capture_output=True, timeout=30)


reason = why_not()
if reason:
    print("SKIPPED: " + reason)
    sys.exit(SKIP)
harness.main(run, scenario="sample-plate.yaml", time_scale=50)
