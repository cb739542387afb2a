# The simulated cell of `hullform-sim serve` on loopback. The simulator picks free ports unless
# told (--gantry-port 1502 --head-port 1503); point the drivers elsewhere with
# --set devices.head.port=N.
cell: {name: sim-cell}
devices:
  gantry:
    transport: tcp
    host: 127.0.0.1
    port: 1502
    unit: 1
    map: ../registers/gantry.yaml
    response_timeout_ms: 300
  head:
    transport: tcp
    host: 127.0.0.1
    port: 1503
    unit: 1
    map: ../registers/head.yaml
    response_timeout_ms: 300
# hullformd's PLC server (the simulator's PLC peer connects here), off the devices' ports.
plc:
  listen_host: 127.0.0.1
  listen_port: 1504
  map: ../registers/plc.yaml
  heartbeat_timeout_ms: 1000
designs_dir: ../../scenarios/designs   # PLATE_ID.yaml: {design: FILE, thickness_mm: H}
# Scratch places, meant to be overridden: --set store.dir=DIR --set control.socket=PATH.
store: {dir: /tmp/hullform-sim/store}
control: {socket: /tmp/hullform-sim/control.sock, operators_group: hullform-op}
cycle:
  tolerance: {max_mm: 10, rms_mm: 3}
  max_iterations: 8
  process_model: ""                    # a process-model YAML; empty = the built-in constants
# The bed's loading zone the gantry scans each iteration (cell frame, mm): where the simulated
# crane puts the sample plate, with room for its placement after a turn-over.
scan: {area_mm: [-100, -1200, 1700, 600], line_spacing_mm: 10, point_spacing_mm: 10, noise_mm: 0.5}
