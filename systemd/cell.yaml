# The cell file hullformd reads under systemd: /etc/hullform/cell.yaml (scripts/install puts
# this example there when none exists). Relative paths resolve against this folder.
# `systemctl reload hullformd` re-reads it: tolerances, budget, scan and designs apply now;
# device, map, PLC and process-model changes once the cell is Stopped or Idle; store and
# control at the next restart.
cell: {name: cell-1}
devices:
  gantry:
    transport: tcp
    host: 192.168.10.11
    port: 502
    unit: 1
    map: registers/gantry.yaml
    response_timeout_ms: 300
  head:
    # An RTU head on a USB-RS485 adapter (the unit allows /dev/ttyUSB*, ttyS*, ttyACM*):
    #   transport: rtu, serial: /dev/ttyUSB0, baud: 19200, parity: E, rs485: true
    transport: tcp
    host: 192.168.10.12
    port: 502
    unit: 1
    map: registers/head.yaml
    response_timeout_ms: 300
# hullformd's PLC server: bind it to the cell's interface only (Modbus has no authentication).
plc:
  listen_host: 192.168.10.1
  listen_port: 1502
  map: registers/plc.yaml
  heartbeat_timeout_ms: 1000
designs_dir: designs                   # PLATE_ID.yaml: {design: FILE, thickness_mm: H}
store: {dir: /var/lib/hullform}        # the unit's StateDirectory
control: {socket: /run/hullform/control.sock, operators_group: hullform-op}
cycle:
  tolerance: {max_mm: 10, rms_mm: 3}
  max_iterations: 8
  process_model: ""                    # a process-model YAML; empty = the built-in constants
scan: {area_mm: [0, -1500, 3000, 1500], line_spacing_mm: 10, point_spacing_mm: 10, noise_mm: 0.5}
