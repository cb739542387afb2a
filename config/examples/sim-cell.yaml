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
