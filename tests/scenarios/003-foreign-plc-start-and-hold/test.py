"""A foreign PLC: Debian's pymodbus (system python) as the cell PLC. It feeds the heartbeat and
the interlocks, resets, starts a cycle by plate id and holds it while a pass heats; the
simulator's head must see the heater go off and no pass start while the cycle is held."""
import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import harness  # noqa: E402
from harness import check  # noqa: E402

from pymodbus.client import ModbusTcpClient  # noqa: E402

# config/registers/plc.yaml, as `hullform registers plc.yaml` lists it.
PLC_HEARTBEAT, UNIT_MODE, PLATE_ID, COMMAND = 0, 1, 10, 26
COMMAND_ACK_SEQ, COMMAND_RESULT, STATE, PHASE, STATUS_WORD, ALARM_WORD = 11, 12, 14, 15, 16, 17
HEARTBEAT_FRESH_BIT = 4
HEATER_PERMISSION, ESTOP_OK, PLATE_PRESENT = 0, 1, 2
RESET, START, STOP, HOLD = 1, 2, 3, 4
IDLE, EXECUTE, HELD, STOPPED = 4, 6, 11, 2
HEATING = 4


class Plc:
    def __init__(self, port):
        self.client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        self.lock = threading.Lock()
        self.seq = 0
        self.running = True
        self.beat = 0
        self.thread = threading.Thread(target=self.heartbeat, daemon=True)

    def connect(self, timeout_s=20):
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            if self.client.connect():
                return
            time.sleep(0.2)
        raise harness.ScenarioFailed("the PLC could not connect to hullformd")

    def heartbeat(self):
        while self.running:
            with self.lock:
                self.beat = (self.beat + 1) % 65536
                self.client.write_register(PLC_HEARTBEAT, self.beat, slave=1)
            time.sleep(0.1)

    def inputs(self, address, count=1):
        with self.lock:
            reply = self.client.read_input_registers(address, count, slave=1)
        check(not reply.isError(), "read input %d: %s" % (address, reply))
        return reply.registers

    def command(self, code, plate_id=""):
        self.seq += 1
        words = []
        text = plate_id.encode().ljust(32, b"\0")
        for i in range(16):
            words.append(text[2 * i] << 8 | text[2 * i + 1])
        with self.lock:
            # plate_id, command and command_seq in one write, command_seq last.
            reply = self.client.write_registers(PLATE_ID, words + [code, self.seq], slave=1)
        check(not reply.isError(), "command write: %s" % reply)
        deadline = time.time() + 10
        while time.time() < deadline:
            ack, result = self.inputs(COMMAND_ACK_SEQ, 2)
            if ack == self.seq and result != 1:
                return result
            time.sleep(0.05)
        raise harness.ScenarioFailed("command %d seq %d was not acknowledged" % (code, self.seq))

    def wait_state(self, state, timeout_s=60, phase=None):
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            s, p = self.inputs(STATE, 2)
            if s == state and (phase is None or p == phase):
                return
            time.sleep(0.05)
        raise harness.ScenarioFailed("PLC: state %d phase %s not reached (state %d)" % (
            state, phase, self.inputs(STATE)[0]))


def run(cell):
    cell.start_sim()
    cell.start_daemon()
    plc = Plc(cell.plc_port)
    plc.connect()
    with plc.lock:
        plc.client.write_register(UNIT_MODE, 1, slave=1)
        plc.client.write_coils(HEATER_PERMISSION, [True, True, True], slave=1)
    plc.thread.start()
    try:
        # As a PLC program would: command only once hullformd reports the heartbeat fresh.
        deadline = time.time() + 20
        while not plc.inputs(STATUS_WORD)[0] & (1 << HEARTBEAT_FRESH_BIT):
            check(time.time() < deadline, "hullformd never reported the PLC heartbeat fresh")
            time.sleep(0.05)
        check(plc.command(RESET) == 2, "Reset was refused")
        plc.wait_state(IDLE, 20)
        check(plc.command(START, "sample-plate") == 2, "Start was refused")
        plc.wait_state(EXECUTE, 60, phase=HEATING)
        cell.wait_event(lambda e: e.get("device") == "head" and e["event"] == "heater_on",
                        60, "heater_on")
        check(plc.command(HOLD) == 2, "Hold was refused")
        plc.wait_state(HELD, 20)
        held_at = time.time()
        check(cell.heater_off_after(held_at), "the heater is on with the cycle held")
        time.sleep(1.0)
        late = [e for e in cell.events() if e.get("device") == "head" and
                e["event"] == "pass_started" and e["wall_s"] > held_at]
        check(not late, "a pass started while the cycle was held: %s" % late)
        check(plc.command(STOP) == 2, "Stop was refused")
        plc.wait_state(STOPPED, 30)
    finally:
        plc.running = False
        plc.thread.join(timeout=2)
        plc.client.close()


harness.main(run, scenario="sample-plate.yaml", time_scale=100, plc=False)
