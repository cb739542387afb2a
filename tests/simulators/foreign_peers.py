#!/usr/bin/python3
"""Foreign Modbus peers against the simulated cell: mbpoll and Debian's pymodbus read every
register of the gantry and head maps from a running `hullform-sim serve` at the addresses
`hullform registers MAP --json` gives, and decode the values the devices hold at power-on.
The head is read again as an RTU unit over a socat pty pair. For plc.yaml (served by
hullformd, not by the simulator) a pymodbus server laid out by the map stands in for
hullformd, and the two peers read back, at the documented addresses, what the simulator's PLC
peer (`serve --plc`) writes there.

Run with Debian's /usr/bin/python3 (python3-pymodbus). Exit 0 when every check passed, 1 on a
failure (each one printed), 77 when a peer is not installed (ctest's skip code).

  foreign_peers.py --sim HULLFORM_SIM --hullform HULLFORM --maps DIR --design PLATE.yaml --work DIR
"""

import argparse
import logging
import asyncio
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

try:
    from pymodbus.client import ModbusSerialClient, ModbusTcpClient
    from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
    from pymodbus.server import StartAsyncTcpServer
except ImportError as error:  # pragma: no cover - depends on the machine
    print(f"foreign_peers: pymodbus is not importable ({error}); apt-get install python3-pymodbus")
    sys.exit(77)

READ_LIMIT = {"holding": 125, "input": 125, "coil": 125, "discrete": 125}  # mbpoll's -c limit
MBPOLL_TYPE = {"coil": "0", "discrete": "1", "input": "3", "holding": "4"}
failures = []
logging.getLogger("pymodbus").setLevel(logging.CRITICAL)  # it logs every disconnect as an error


def check(condition, what):
    if not condition:
        failures.append(what)
        print("FAIL:", what)
    return condition


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def load_map(hullform, path):
    out = subprocess.run([hullform, "registers", path, "--json"], check=True, capture_output=True,
                         text=True)
    return json.loads(out.stdout)


# === The two peers' reads: raw registers (ints) or bits (0/1) of one entry

class Link:
    """Where the peers reach a device: Modbus TCP on loopback, or RTU on a serial line."""

    def __init__(self, port=None, serial=None, unit=1, baud=115200):
        self.port, self.serial, self.unit, self.baud = port, serial, unit, baud

    def pymodbus_client(self):
        if self.serial:
            return ModbusSerialClient(port=self.serial, baudrate=self.baud, parity="N", timeout=1)
        return ModbusTcpClient("127.0.0.1", port=self.port, timeout=2)

    def mbpoll_target(self):
        if self.serial:
            return ["-m", "rtu", "-a", str(self.unit), "-b", str(self.baud), "-P", "none",
                    self.serial]
        return ["-m", "tcp", "-a", str(self.unit), "-p", str(self.port), "127.0.0.1"]

    def __str__(self):
        return f"RTU {self.serial} unit {self.unit}" if self.serial else f"TCP port {self.port}"


def pymodbus_read(client, table, address, size, unit=1):
    out = []
    for start in range(address, address + size, READ_LIMIT[table]):
        n = min(READ_LIMIT[table], address + size - start)
        if table == "holding":
            reply = client.read_holding_registers(start, n, slave=unit)
        elif table == "input":
            reply = client.read_input_registers(start, n, slave=unit)
        elif table == "coil":
            reply = client.read_coils(start, n, slave=unit)
        else:
            reply = client.read_discrete_inputs(start, n, slave=unit)
        if reply.isError():
            raise RuntimeError(f"pymodbus {table} {start}+{n}: {reply}")
        out += [int(v) for v in (reply.registers if table in ("holding", "input")
                                 else reply.bits[:n])]
    return out


def mbpoll(link, table, address, n, kind=""):
    target = link.mbpoll_target()
    command = ["mbpoll", *target[:-1], "-t", MBPOLL_TYPE[table] + kind, "-0", "-r", str(address),
               "-c", str(n), "-1", "-o", "2", target[-1]]
    if kind:
        command.insert(-1, "-B")
    out = subprocess.run(command, capture_output=True, text=True, timeout=20)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(command)}: exit {out.returncode}: {out.stdout}{out.stderr}")
    values = {}
    for line in out.stdout.splitlines():
        # "[110]: 	123" (16-bit, bits) or "[110]: 	1.5" (float)
        if line.startswith("[") and "]:" in line:
            ref, value = line[1:].split("]:", 1)
            values[int(ref)] = value.strip()
    return values


def mbpoll_read(link, table, address, size):
    out = []
    for start in range(address, address + size, READ_LIMIT[table]):
        n = min(READ_LIMIT[table], address + size - start)
        values = mbpoll(link, table, start, n)
        out += [int(values[a].split()[0]) for a in range(start, start + n)]  # "65535 (-1)"
    return out


# === Decoding, from the map's JSON alone

def decode(entry, words, word_order):
    kind = entry["type"]
    if kind == "bool":
        return [bool(b) for b in words]
    if kind == "ascii":
        text = b"".join(struct.pack(">H", w) for w in words)
        return text.split(b"\0", 1)[0].decode("ascii")
    values = []
    step = 2 if kind in ("u32", "i32", "f32") else 1
    for i in range(0, len(words), step):
        if step == 1:
            raw = struct.pack(">H", words[i])
        else:
            high, low = (words[i], words[i + 1]) if word_order == "big" else (words[i + 1], words[i])
            raw = struct.pack(">HH", high, low)
        fmt = {"u16": ">H", "i16": ">h", "u32": ">I", "i32": ">i", "f32": ">f"}[kind]
        values.append(struct.unpack(fmt, raw)[0] * entry["scale"])
    return values


# === The simulator's devices at power-on

def power_on_values(device_map):
    """What the device's description says it holds at power-on; everything else is 0."""
    regs = {e["name"]: e for e in device_map["registers"]}
    values = {"device_name": device_map["device"], "map_version": 1, "firmware_version": 100,
              "watchdog_timeout_ms": 1000, "estop_ok": True}
    if device_map["device"] == "heating-head":
        values.update({"last_stored_pass": 65535, "last_done_pass": 65535,
                       "interrupted_pass": 65535, "coil_temperature_c": 25.0,
                       "heater_permission": True,
                       "status_word": (1 << 3) | (1 << 4)})  # heater permission, e-stop closed
    else:
        values.update({"scan_points_per_page": regs["scan_page_profile"]["count"],
                       "status_word": 1 << 3})  # e-stop chain closed
    return values


def expected_of(entry, power_on):
    value = power_on.get(entry["name"])
    if entry["type"] == "ascii":
        return value or ""
    if entry["type"] == "bool":
        return [bool(value)] * entry["count"]
    return [float(value or 0)] * entry["count"]


def start_serve(sim, scenario, work, extra=()):
    command = [sim, "serve", scenario, "--events", os.path.join(work, "events.jsonl"),
               "--state-dir", os.path.join(work, "state"), *extra]
    stderr = open(os.path.join(work, "serve.stderr"), "w")
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=stderr, text=True)
    line = process.stdout.readline()
    if not line:
        process.wait(10)
        raise RuntimeError(f"hullform-sim serve printed no endpoints (exit {process.returncode}); "
                           f"see {work}/serve.stderr")
    return process, json.loads(line)


def stop(process):
    process.send_signal(signal.SIGTERM)
    check(process.wait(10) == 0, "hullform-sim serve exits 0 on SIGTERM")


def read_device(device_map, link):
    """Every entry with both peers; the values decoded."""
    client = link.pymodbus_client()
    check(client.connect(), f"pymodbus connects to {device_map['device']} ({link})")
    order = device_map["word_order"]
    power_on = power_on_values(device_map)
    for entry in device_map["registers"]:
        where = f"{device_map['device']} {entry['name']} ({entry['table']} {entry['address']}" \
                f"+{entry['size']}, {link})"
        if entry["name"] == "device_heartbeat":
            first = pymodbus_read(client, entry["table"], entry["address"], 1, link.unit)[0]
            time.sleep(0.35)
            second = mbpoll_read(link, entry["table"], entry["address"], 1)[0]
            check(first != second, f"{where}: changes (read {first}, then {second})")
            continue
        by_pymodbus = pymodbus_read(client, entry["table"], entry["address"], entry["size"],
                                    link.unit)
        by_mbpoll = mbpoll_read(link, entry["table"], entry["address"], entry["size"])
        check(by_pymodbus == by_mbpoll, f"{where}: pymodbus and mbpoll read the same registers")
        value = decode(entry, by_pymodbus, order)
        check(value == expected_of(entry, power_on),
              f"{where}: power-on value {value!r:.80}, expected {expected_of(entry, power_on)!r:.80}")
        if entry["type"] == "f32" and order == "big":
            floats = mbpoll(link, entry["table"], entry["address"], min(entry["count"], 62), ":float")
            check([float(floats[entry["address"] + 2 * i]) for i in range(min(entry["count"], 62))]
                  == value[:62], f"{where}: mbpoll's own big-endian float decoding agrees")
    # One register past the device's last entry of a table is outside the map: exception 02.
    last_input = max(e["address"] + e["size"] for e in device_map["registers"]
                     if e["table"] == "input")
    reply = client.read_input_registers(last_input, 1, slave=link.unit)
    check(reply.isError() and getattr(reply, "exception_code", None) == 2,
          f"{device_map['device']}: input {last_input}, past the map, answers exception 02")
    client.close()
    print(f"foreign_peers: {device_map['device']} ({link}): {len(device_map['registers'])} entries "
          "read by pymodbus and mbpoll")


# === plc.yaml: a pymodbus server laid out by the map, as hullformd will serve it

def serve_plc(plc_map, port, ready, stopping):
    sizes = {t: 1 + max([e["address"] + e["size"] - 1 for e in plc_map["registers"]
                         if e["table"] == t] or [0]) for t in MBPOLL_TYPE}
    store = ModbusSlaveContext(di=ModbusSequentialDataBlock(0, [0] * sizes["discrete"]),
                               co=ModbusSequentialDataBlock(0, [0] * sizes["coil"]),
                               hr=ModbusSequentialDataBlock(0, [0] * sizes["holding"]),
                               ir=ModbusSequentialDataBlock(0, [0] * sizes["input"]),
                               zero_mode=True)
    context = ModbusServerContext(slaves=store, single=True)
    host_heartbeat = next(e for e in plc_map["registers"] if e["name"] == "host_heartbeat")

    async def run():
        server = await StartAsyncTcpServer(context=context, address=("127.0.0.1", port),
                                           defer_start=True)
        task = asyncio.ensure_future(server.serve_forever())
        ready.set()
        beat = 0
        while not stopping.is_set():  # hullformd's host heartbeat, every 100 ms
            beat = (beat + 1) & 0xFFFF
            store.setValues(4, host_heartbeat["address"], [beat])
            await asyncio.sleep(0.1)
        await server.shutdown()
        task.cancel()

    asyncio.run(run())


def check_plc(args, work):
    plc_map = load_map(args.hullform, os.path.join(args.maps, "plc.yaml"))
    port = free_port()
    ready, stopping = threading.Event(), threading.Event()
    thread = threading.Thread(target=serve_plc, args=(plc_map, port, ready, stopping), daemon=True)
    thread.start()
    check(ready.wait(10), "the pymodbus PLC server starts")
    scenario = os.path.join(work, "plc-scenario.yaml")
    with open(scenario, "w") as f:
        f.write(scenario_text(args.design) +
                "plc: {script: [{at_s: 1, command: start, plate: P-17}]}\n")
    process, _ = start_serve(args.sim, scenario, work,
                             ["--time-scale", "100", "--plc", f"127.0.0.1:{port}"])
    regs = {e["name"]: e for e in plc_map["registers"]}
    expected = {"heater_permission": [True], "estop_ok": [True], "plate_present": [True],
                "command": [2.0], "command_seq": [1.0], "plate_id": "P-17"}
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    check(client.connect(), "pymodbus connects to the PLC server")

    def values(entry, reader):
        words = reader(entry["table"], entry["address"], entry["size"])
        return decode(entry, words, plc_map["word_order"])

    by_pymodbus = lambda e: values(e, lambda t, a, n: pymodbus_read(client, t, a, n))
    by_mbpoll = lambda e: values(e, lambda t, a, n: mbpoll_read(Link(port), t, a, n))
    until = time.time() + 10
    while time.time() < until and any(by_pymodbus(regs[n]) != v for n, v in expected.items()):
        time.sleep(0.1)
    for name, value in expected.items():
        check(by_mbpoll(regs[name]) == value,
              f"cell-plc {name} (holding/coil {regs[name]['address']}): the simulator's PLC "
              f"wrote {value!r}, mbpoll reads {by_mbpoll(regs[name])!r}")
    beat = regs["plc_heartbeat"]
    first = by_pymodbus(beat)[0]
    time.sleep(0.35)
    check(by_mbpoll(beat)[0] != first, "cell-plc plc_heartbeat (holding "
          f"{beat['address']}): the simulator's PLC changes it")
    # The rest of the map reads at its addresses with both peers, the same registers.
    for entry in plc_map["registers"]:
        if entry["name"] in ("plc_heartbeat", "host_heartbeat"):
            continue
        a = pymodbus_read(client, entry["table"], entry["address"], entry["size"])
        b = mbpoll_read(Link(port), entry["table"], entry["address"], entry["size"])
        check(a == b, f"cell-plc {entry['name']}: pymodbus and mbpoll read the same registers")
    client.close()
    stop(process)
    stopping.set()
    thread.join(10)
    print(f"foreign_peers: cell-plc: {len(plc_map['registers'])} entries read by pymodbus and "
          "mbpoll from a pymodbus server laid out by plc.yaml; what the simulator's PLC writes "
          "lies at the documented addresses")


def check_rtu(args, work, scenario):
    """The head as RTU unit 7 on one end of a socat pty pair, the peers on the other."""
    if shutil.which("socat") is None:
        print("foreign_peers: socat is not installed; the RTU pass is skipped")
        return
    a, b = os.path.join(work, "ttyV0"), os.path.join(work, "ttyV1")
    socat = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"])
    try:
        for _ in range(200):
            if os.path.exists(a) and os.path.exists(b):
                break
            time.sleep(0.01)
        process, endpoints = start_serve(args.sim, scenario, work,
                                         ["--head-serial", a, "--baud", "115200", "--unit", "7"])
        try:
            check(endpoints["head"].get("serial") == a, "serve says the head's serial line")
            read_device(load_map(args.hullform, os.path.join(args.maps, "head.yaml")),
                        Link(serial=b, unit=7))
        finally:
            stop(process)
    finally:
        socat.terminate()
        socat.wait(10)


def scenario_text(design):
    return (f"name: foreign-peers\ndesign: {os.path.abspath(design)}\nthickness_mm: 29\n"
            "plant: {mesh_edge_mm: 60}\nseed: 3\n")


def main():
    parser = argparse.ArgumentParser()
    for option in ("--sim", "--hullform", "--maps", "--design", "--work"):
        parser.add_argument(option, required=True)
    args = parser.parse_args()
    if shutil.which("mbpoll") is None:
        print("foreign_peers: mbpoll is not installed (apt-get install mbpoll)")
        return 77
    work = args.work
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    scenario = os.path.join(work, "scenario.yaml")
    with open(scenario, "w") as f:
        f.write(scenario_text(args.design))
    process, endpoints = start_serve(args.sim, scenario, work)
    try:
        for device, file in (("gantry", "gantry.yaml"), ("head", "head.yaml")):
            read_device(load_map(args.hullform, os.path.join(args.maps, file)),
                        Link(endpoints[device]["port"]))
    finally:
        stop(process)
    check_rtu(args, work, scenario)
    check_plc(args, work)
    if failures:
        print(f"foreign_peers: {len(failures)} checks failed")
        return 1
    shutil.rmtree(work, ignore_errors=True)
    print("foreign_peers: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
