# Register map of the induction heating head (Modbus server; hullformd is the client).
# Addresses are 0-based PDU addresses; 32-bit values high word first (word_order: big).
# Enumerations and bit words list their values after "Codes:" or "Bits:" in the description.
#
# Commands: write the arguments (holding 10..16; 17 is spare), `command` and `command_seq` in ONE
# write (holding 10..19, command_seq last). The head acts once per change of command_seq (0 is never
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
  - name: spare_17
    table: holding
    address: 17
    type: u16
    access: rw
    description: "Unused; here so that the arguments, command and command_seq are one gapless write (10..19). Its value is ignored."
  - name: command
    table: holding
    address: 18
    type: u16
    access: rw
    description: "Command code, acted on when command_seq changes. Codes: 1 = reset (clear latched alarms whose cause is gone); 2 = begin job (job_id, job_pass_count; clears the stored job); 3 = store pass (the pass buffer); 4 = verify job (job_crc32); 5 = start (start_pass, start_pass_count); 6 = stop (heater off, motion stopped, the running pass interrupted; the job stays verified); 7 = abort (heater off at once, the stored job cleared)."
  - name: command_seq
    table: holding
    address: 19
    type: u16
    access: rw
    description: "Sequence number of the command, written last (in the same write as command). A new value (not 0) makes the head act once; the same value again does nothing, so a resend after a reconnect never runs a pass twice."
  # === Pass buffer (holding): one pass, stored by command 3
  - name: pass_index
    table: holding
    address: 100
    type: u16
    access: rw
    description: "Index of the pass in the buffer, 0 .. job_pass_count-1."
  - name: pass_point_count
    table: holding
    address: 101
    type: u16
    access: rw
    description: "Vertices of the pass's polyline, 2-100."
  - name: pass_side
    table: holding
    address: 102
    type: u16
    access: rw
    description: "Face the pass heats. Codes: 0 = top; 1 = bottom."
  - name: pass_power_kw
    table: holding
    address: 104
    type: f32
    unit: kW
    access: rw
    description: "Heater power during the pass."
  - name: pass_path_mm
    table: holding
    address: 110
    type: f32
    count: 300
    unit: mm
    access: rw
    description: "The pass's polyline in the cell frame: x, y, z of vertex 0, then of vertex 1, ... (pass_point_count vertices, up to 100)."
  - name: pass_speed_mm_s
    table: holding
    address: 710
    type: f32
    count: 99
    unit: mm/s
    access: rw
    description: "Travel speed per segment: entry k applies from vertex k to vertex k+1 (pass_point_count-1 entries)."
  # === Identity and handshake (input)
  - name: device_name
    table: input
    address: 0
    type: ascii
    count: 8
    access: r
    description: "Device name, ASCII, two characters a register (high byte first), padded with NUL: heating-head."
  - name: map_version
    table: input
    address: 8
    type: u16
    access: r
    description: "Version of this register map (1). A client refuses a device whose map version it does not know."
  - name: firmware_version
    table: input
    address: 9
    type: u16
    access: r
    description: "Firmware version, major x 100 + minor."
  - name: device_heartbeat
    table: input
    address: 10
    type: u16
    access: r
    description: "Incremented by the head every 100 ms (wraps): a value that stops changing means the head's controller hangs."
  - name: command_ack_seq
    table: input
    address: 11
    type: u16
    access: r
    description: "Echo of the last command_seq the head acted on (accepted or refused); 0 after power-on."
  - name: command_result
    table: input
    address: 12
    type: u16
    access: r
    description: "Outcome of the command in command_ack_seq. Codes: 0 = none; 1 = busy (accepted, running); 2 = done; 3 = refused (see command_reason); 4 = failed (accepted, then ended early: see command_reason)."
  - name: command_reason
    table: input
    address: 13
    type: u16
    access: r
    description: "Why the command in command_ack_seq was refused or failed. Codes: 0 = none; 1 = unknown command; 2 = not allowed in this state; 3 = argument out of range; 4 = e-stop; 5 = alarm latched; 7 = no verified job; 8 = CRC-32 mismatch; 9 = no heater permission; 10 = job incomplete (a pass not stored); 11 = stopped by command; 12 = host heartbeat lost."
  - name: state
    table: input
    address: 14
    type: u16
    access: r
    description: "Head state. Codes: 0 = idle, no job; 1 = loading (job begun, passes being stored); 2 = ready (job verified); 3 = heating (a pass runs); 4 = stopping; 5 = alarm (latched, needs reset); 6 = e-stop."
  - name: status_word
    table: input
    address: 15
    type: u16
    access: r
    description: "Live status bits. Bits: 0 = job verified; 1 = heater on; 2 = pass running; 3 = heater permission; 4 = e-stop chain closed; 5 = alarm active; 6 = host heartbeat fresh."
  - name: alarm_word
    table: input
    address: 16
    type: u16
    access: r
    description: "Latched alarms, cleared only by command 1 (reset) once the cause is gone. Bits: 0 = e-stop; 1 = host heartbeat lost; 2 = heater fault; 3 = coolant flow low; 4 = motion fault; 5 = coil over-temperature; 6 = heater permission lost during a pass."
  - name: alarm_first_out
    table: input
    address: 17
    type: u16
    access: r
    description: "First alarm latched since the last reset, as its bit number + 1 (0 = none). Codes: 0 = none; 1 = e-stop; 2 = host heartbeat lost; 3 = heater fault; 4 = coolant flow low; 5 = motion fault; 6 = coil over-temperature; 7 = heater permission lost during a pass."
  # === Job read-back (input)
  - name: stored_job_id
    table: input
    address: 20
    type: u32
    access: r
    description: "job_id of the stored job (0 = none)."
  - name: stored_pass_count
    table: input
    address: 22
    type: u16
    access: r
    description: "Distinct passes stored for the job so far; equal to job_pass_count when the upload is complete."
  - name: stored_job_crc32
    table: input
    address: 23
    type: u32
    access: r
    description: "CRC-32 over the stored passes 0 .. stored_pass_count-1 (see the file header); compared with the client's before command 4."
  - name: last_stored_pass
    table: input
    address: 25
    type: u16
    access: r
    description: "pass_index of the last pass stored by command 3 (65535 = none)."
  - name: last_stored_pass_crc32
    table: input
    address: 26
    type: u32
    access: r
    description: "CRC-32 of that pass's record as stored."
  # === Progress (input)
  - name: run_job_id
    table: input
    address: 30
    type: u32
    access: r
    description: "job_id of the job running or last run (0 = none)."
  - name: run_pass_index
    table: input
    address: 32
    type: u16
    access: r
    description: "Index of the pass running, or of the last one run."
  - name: run_fraction
    table: input
    address: 33
    type: f32
    access: r
    description: "Fraction of the running pass done, by length along its polyline, 0 to 1."
  - name: last_done_pass
    table: input
    address: 35
    type: u16
    access: r
    description: "Index of the last pass of run_job_id heated to its end (65535 = none). The source of truth for the daemon's pass journal."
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
  - name: heater_permission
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
