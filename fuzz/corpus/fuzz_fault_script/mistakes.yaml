- at: {sim_s: 5, event: scan_done}
  device: plc
  action: explode
  for_s: [1]
