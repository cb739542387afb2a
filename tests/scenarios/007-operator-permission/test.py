"""Who may command: a uid outside the operators' group (and not root) may read the status but
every command is refused with exit 1 and the reason; root may command."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

NOBODY = 65534


def run(cell):
    cell.start_sim()
    cell.start_daemon()
    cell.wait_ready()
    os.chmod(cell.dir, 0o755)
    status = cell.ctl("status", as_user=NOBODY)
    check(status.returncode == 0, "status refused to a reader: " + status.stderr)
    for args in (["reset"], ["start", "--plate", "P-1", "--design", "x.yaml"], ["abort"],
                 ["resume"]):
        r = cell.ctl(*args, as_user=NOBODY, expect_ok=False)
        check(r.returncode == 1, "%s by uid %d: exit %d" % (args, NOBODY, r.returncode))
        check("operator" in r.stderr or "permission" in r.stderr or "may not" in r.stderr,
              "%s: the refusal does not say why: %s" % (args, r.stderr))
    check(cell.status()["state"] == "Stopped", "a refused command changed the state")
    cell.ctl("reset")
    cell.wait_state("Idle", 30)


# Another uid must reach the control socket: the cell's folder goes under /tmp, since the build
# tree may lie in a folder only root can enter (a checkout made by `mktemp -d` is 0700).
harness.main(run, scenario="sample-plate.yaml", time_scale=100, base_dir="/tmp")
