- at: {event: connected, device: head}
  device: head
  action: drop_connection
- at: {sim_s: 5}
  device: gantry
  action: freeze
  for_s: 1.5
- at: {event: pass_started, pass: 2}
  device: head
  action: delay_replies
  ms: 400
  for_s: 10
- at: {event: scan_started, occurrence: 2}
  device: gantry
  action: exception
  code: 6
  for_s: 2
- at: {sim_s: 30}
  device: head
  action: corrupt_transaction_id
  count: 2
- at: {event: pass_started, pass: 0}
  device: head
  action: alarm
  code: 3
- at: {event: job_uploaded}
  device: head
  action: estop
  for_s: 0.6
- at: {event: heater_on, job_id: 2}
  device: head
  action: power_cycle
- at: {sim_s: 1}
  device: crane
  action: move_plate
  dx_mm: 100
  dy_mm: -40
  yaw_deg: 2
