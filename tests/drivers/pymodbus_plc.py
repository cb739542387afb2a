# A foreign PLC for the server tests: Debian's python3-pymodbus (3.0.0rc1) client, run with
# /usr/bin/python3, against a ModbusServer laid out by config/registers/plc.yaml. It reads and
# writes at the map's documented addresses and prints what it saw as one JSON line.
# Usage: pymodbus_plc.py PORT
import json
import logging
import struct
import sys

from pymodbus.client import ModbusTcpClient

logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
client = ModbusTcpClient("127.0.0.1", port=int(sys.argv[1]), timeout=2)
if not client.connect():
    print(json.dumps({"error": "cannot connect"}))
    sys.exit(1)
out = {}


def registers(response):
    return None if response.isError() else list(response.registers)


def bits(response, count):
    return None if response.isError() else [int(b) for b in response.bits[:count]]


# hullformd's side (input registers, discrete inputs), as the test's owner set it.
name = registers(client.read_input_registers(0, 8, slave=1))
out["device_name"] = None if name is None else b"".join(
    struct.pack(">H", w) for w in name).rstrip(b"\0").decode("ascii")
out["map_version"] = registers(client.read_input_registers(8, 1, slave=1))
out["state"] = registers(client.read_input_registers(14, 1, slave=1))
floats = registers(client.read_input_registers(22, 4, slave=1))
out["last_max_mm"], out["last_rms_mm"] = (None, None) if floats is None else struct.unpack(
    ">ff", struct.pack(">HHHH", *floats))  # word order big: high word first
out["discrete"] = bits(client.read_discrete_inputs(0, 3, slave=1), 3)
# The PLC's side: a heartbeat, a Start for plate P-1001 in one write (holding 10..27,
# command_seq last), the interlock coils.
out["heartbeat_written"] = not client.write_register(0, 4711, slave=1).isError()
plate = b"P-1001".ljust(32, b"\0")
words = [struct.unpack(">H", plate[i:i + 2])[0] for i in range(0, 32, 2)] + [2, 7]
out["command_written"] = not client.write_registers(10, words, slave=1).isError()
out["coils_written"] = not client.write_coils(0, [True, True, False], slave=1).isError()
out["coils"] = bits(client.read_coils(0, 3, slave=1), 3)
out["command"] = registers(client.read_holding_registers(26, 2, slave=1))
# Outside every entry: exception 02.
refused = client.read_holding_registers(2, 1, slave=1)
out["gap_exception"] = getattr(refused, "exception_code", None)
client.close()
print(json.dumps(out))
