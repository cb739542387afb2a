# Register map of the induction heating head (Modbus server; hullformd is the client).
# Addresses are 0-based PDU addresses; 32-bit values high word first (word_order: big).
# Enumerations and bit words list their values after "Codes:" or "Bits:" in the description.
#
# Commands: write the arguments (holding 10..17), `command` and `command_seq` in ONE write
# (holding 10..19, command_seq last). The head acts once per change of command_seq (0 is never
# used) and echoes it in command_ack_seq with command_result / command_reason.
#
# Job upload, pass by pass:
#  1. command 2 (begin job) with job_id and job_pass_count: the stored job is cleared.
#  2. for each pass: write the pass buffer (holding 100..907: pass_index, pass_point_count,
#     pass_side, pass_power_kw, the first pass_point_count vertices of pass_path_mm and the
#     first pass_point_count-1 speeds of pass_speed_mm_s; writes of at most 123 registers),
#     then command 3 (store pass). last_stored_pass and last_stored_pass_crc32 echo it; a pass
#     whose CRC-32 differs from the client's is simply stored again.
#  3. read back stored_job_id, stored_pass_count and stored_job_crc32 and compare them with the
#     job; then command 4 (verify) with job_crc32: the job is verified (job_verified = 1) only
#     when every pass is stored and the CRC-32 values agree.
#  4. command 5 (start) with start_pass and start_pass_count: refused unless the job is
#     verified, heater_permission = 1, estop_ok = 1, no alarm is latched and the host heartbeat
#     is fresh.
#
# CRC-32: IEEE 802.3 (zlib's crc32: reflected polynomial 0xEDB88320, initial value 0xFFFFFFFF,
# final XOR 0xFFFFFFFF). A pass's record is the registers pass_index, pass_point_count,
# pass_side, pass_power_kw (2), the pass_point_count vertices of pass_path_mm (6 each) and the
# pass_point_count-1 speeds (2 each), each register as two bytes, high byte first. The pass
# CRC-32 is over its record; the job CRC-32 is over the records of passes 0 .. count-1 in order.
#
# The head stops heating by itself (heater off, motion stopped, the pass interrupted, alarm
# latched) within watchdog_timeout_ms of host_heartbeat stopping to change, on e-stop, on
# heater_permission dropping and on any alarm.
device: heating-head
word_order: big
registers:
  # === Client writes (holding)
  - name: host_heartbeat
    table: holding
    address: 0
    type: u16
    access: rw
    description: "Incremented by the client every 100-250 ms (wraps at 65535). Unchanged for watchdog_timeout_ms: heater off, the running pass interrupted, alarm bit 1 latched."
  - name: watchdog_timeout_ms
    table: holding
    address: 1
    type: u16
    unit: ms
    access: rw
    description: "Comms watchdog on host_heartbeat, 100-10000 ms; power-on value 1000. Values outside the range are refused with exception 03."
  - name: job_id
    table: holding
    address: 10
    type: u32
    access: rw
    description: "Argument of command 2 (begin job): the job's id (not 0), unique per job of a cycle."
  - name: job_pass_count
    table: holding
    address: 12
    type: u16
    access: rw
    description: "Argument of command 2 (begin job): passes in the job, 1-500."
  - name: job_crc32
    table: holding
    address: 13
    type: u32
    access: rw
    description: "Argument of command 4 (verify): the client's CRC-32 of the whole job (see the file header)."
  - name: start_pass
    table: holding
    address: 15
    type: u16
    access: rw
    description: "Argument of command 5 (start): index of the first pass to run (passes run in index order)."
  - name: start_pass_count
    table: holding
    address: 16
    type: u16
    access: rw
    description: "Argument of command 5 (start): how many passes to run from start_pass; 0 = to the end of the job."
  - name: command
    table: holding
    address: 18
    type: u16
    access: rw
    description: "Command code, acted on when command_seq changes. Codes: 1 = reset (clear latched alarms whose cause is gone); 2 = begin job (job_id, job_pass_count; clears the stored job); 3 = store pass (the pass buffer); 4 = verify job (job_crc32);÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷÷ 5 = start (sta of run_job_id heated to its end (65535 = none). The source of truth for the daemon's pass journal."
  - name: passes_done
    table: input
    address: 36
    type: u16
    access: r
    description: "Passes of run_job_id heated to their end since the job was begun."
  - name: interrupted_pass
    table: input
    address: 37
    type: u16
    access: r
    description: "Index of the last pass stopped before its end (stop, abort, watchdog, e-stop, alarm), 65535 = none."
  - name: interrupted_fraction
    table: input
    address: 38
    type: f32
    access: r
    description: "How far interrupted_pass got, 0 to 1: the plate was heated over that part only."
  - name: heater_power_kw
    table: input
    address: 40
    type: f32
    unit: kW
    access: r
    description: "Measured heater power (0 when the heater is off)."
  - name: head_x_mm
    table: input
    address: 42
    type: f32
    unit: mm
    access: r
    description: "Heating head X in the cell frame."
  - name: head_y_mm
    table: input
    address: 44
    type: f32
    unit: mm
    access: r
    description: "Heating head Y in the cell frame."
  - name: coil_temperature_c
    table: input
    address: 46
    type: i16
    scale: 0.1
    unit: degC
    access: r
    description: "Induction coil temperature (raw value in tenths of a degree)."
  # === Bits (discrete inputs)
  - name: heater_on
    table: discrete
    address: 0
    type: bool
    access: r
    description: "1 while the heater output is on; it is on only while a pass runs."
  - name: estop_ok
    table: discrete
    address: 1
    type: bool
    access: r
    description: "1 while the head's e-stop chain is closed; 0 = e-stop (heater off, alarm bit 0 latched)."
  - name: i32ter_permission
    table: discrete
    address: 2
    type: bool
    access: r
    description: "The heater-permission input wired from the cell PLC: start is refused and a running pass stops while it is 0."
  - name: job_verified
    table: discrete
    address: 3
    type: bool
    access: r
    description: "1 once command 4 verified the stored job; cleared by command 2 or 7 and by storing a pass."
  - name: alarm_active
    table: discrete
    address: 4
    type: bool
    access: r
    description: "1 while any alarm is latched (alarm_word not 0)."
