# Register map hullformd serves to the cell PLC (hullformd is the Modbus server, the PLC the
# client; `access` is as the PLC sees it). Addresses are 0-based PDU addresses; 32-bit values
# high word first (word_order: big). Enumerations and bit words list their values after
# "Codes:" or "Bits:" in the description.
#
# Heartbeats: the PLC changes plc_heartbeat at least every 250 ms; when it stays unchanged for
# the cell file's plc.heartbeat_timeout_ms, hullformd holds the cycle (heater off first).
# hullformd changes host_heartbeat every 100-250 ms; the PLC runs a timer on it and, when it
# stops changing, drops heater permission through its own output and latches its alarm.
#
# Commands: write plate_id (for Start), `command` and `command_seq` in ONE write (holding
# 10..27, command_seq last). hullformd acts once per change of command_seq (0 is never used)
# and echoes it in command_ack_seq with command_result / command_reason. After a reconnect the
# PLC reads command_ack_seq first and resends only if it still shows the old number.
#
# Interlocks: hullformd observes e-stop, heater permission and plate presence (coils the PLC
# writes from its hard-wired inputs); it is never a safety function. Before every pass it
# checks estop_ok, heater_permission, plate_present and a fresh plc_heartbeat.
#
# Turn-over: to have the plate turned, hullformd increments turn_over_request (0 = none). The
# PLC's crane turns the plate, puts it down and writes the same number to turn_over_done.
device: cell-plc
word_order: big
registers:
  # === PLC writes (holding)
  - name: plc_heartbeat
    table: holding
    address: 0
    type: u16
    access: rw
    description: "Changed by the PLC at least every 250 ms (a counter or a toggle). Stale for plc.heartbeat_timeout_ms: hullformd holds the cycle with the heater off and latches alarm bit 1."
  - name: unit_mode
    table: holding
    address: 1
    type: u16
    access: rw
    description: "PackML unit mode the PLC asks for; hullformd runs cycles in production only. Codes: 1 = production; 2 = maintenance; 3 = manual."
  - name: plate_id
    table: holding
    address: 10
    type: ascii
    count: 16
    access: rw
    description: "Argument of command 2 (Start): the plate's id, ASCII, up to 32 characters, two a register (high byte first), padded with NUL. hullformd reads designs_dir/PLATE_ID.yaml for its design and thickness."
  - name: command
    table: holding
    address: 26
    type: u16
    access: rw
    description: "PackML command, acted on when command_seq changes. Codes: 1 = Reset; 2 = Start; 3 = Stop; 4 = Hold; 5 = Unhold; 8 = Abort; 9 = Clear."
  - name: command_seq
    table: holding
    address: 27
    type: u16
    access: rw
    description: "Sequence number of the command, written last (in the same write as command). A new value (not 0) makes hullformd act once; the same value again does nothing."
  - name: turn_over_done
    table: holding
    address: 28
    type: u16
    access: rw
    description: "Written by the PLC when the crane has turned the plate and put it down: the turn_over_request number it completed."
  # === hullformd writes (input)
  - name: device_name
    table: input
    address: 0
    type: ascii
    count: 8
    access: r
    description: "Server name, ASCII, two characters a register (high byte first), padded with NUL: hullformd."
  - name: map_version
    table: input
    address: 8
    type: u16
    access: r
    description: "Version of this register map (1)."
  - name: software_version
    table: input
    address: 9
    type: u16
    access: r
    description: "hullformd version, major x 100 + minor."
  - name: host_heartbeat
    table: input
    address: 10
    type: u16
    access: r
    description: "Incremented by hullformd every 100-250 ms (wraps). The PLC drops heater permission when it stops changing."
  - name: command_ack_seq
    table: input
    address: 11
    type: u16
    access: r
    description: "Echo of the last command_seq hullformd acted on (accepted or refused); 0 after start."
  - name: command_result
    table: input
    address: 12
    type: u16
    access: r
    description: "Outcome of the command in command_ack_seq. Codes: 0 = none; 1 = busy (accepted, state changing); 2 = done; 3 = refused (see command_reason)."
  - name: command_reason
    table: input
    address: 13
    type: u16
    access: r
    description: "Why the command in command_ack_seq was refused. Codes: 0 = none; 1 = unknown command; 2 = not allowed in this state; 3 = no design for plate_id; 4 = interlock not ready (e-stop, heater permission or plate); 5 = a device is not live; 6 = not in production mode; 7 = an interrupted cycle waits for an operator's decision."
  - name: state
    table: input
    address: 14
    type: u16
    access: r
    description: "PackML state of the cycle. Codes: 0 = Undefined; 1 = Clearing; 2 = Stopped; 3 = Starting; 4 = Idle; 5 = Suspended; 6 = Execute; 7 = Stopping; 8 = Aborting; 9 = Aborted; 10 = Holding; 11 = Held; 12 = Unholding; 13 = Suspending; 14 = Unsuspending; 15 = Resetting; 16 = Completing; 17 = Complete."
  - name: phase
    table: input
    address: 15
    type: u16
    access: r
    description: "Phase of Execute. Codes: 0 = none; 1 = scanning; 2 = comparing; 3 = planning; 4 = heating; 5 = turning over."
  - name: status_word
    table: input
    address: 16
    type: u16
    access: r
    description: "Live status bits. Bits: 0 = within tolerance; 1 = gantry live; 2 = heating head live; 3 = heater on; 4 = plc heartbeat fresh; 5 = an interrupted cycle waits; 6 = alarm active."
  - name: alarm_word
    table: input
    address: 17
    type: u16
    access: r
    description: "Latched alarms, cleared only by Reset (or Clear after an Abort) once the cause is gone. Bits: 0 = e-stop; 1 = plc heartbeat lost; 2 = gantry link lost; 3 = heating head link lost; 4 = gantry alarm; 5 = heating head alarm; 6 = heater permission lost during a pass; 7 = plate missing; 8 = scan failed; 9 = planning failed; 10 = turn-over timed out; 11 = compare ambiguous (an operator must confirm the placement)."
  - name: alarm_first_out
    table: input
    address: 18
    type: u16
    access: r
    description: "First alarm latched since the last Reset, as its bit number + 1. Codes: 0 = none; 1 = e-stop; 2 = plc heartbeat lost; 3 = gantry link lost; 4 = heating head link lost; 5 = gantry alarm; 6 = heating head alarm; 7 = heater permission lost during a pass; 8 = plate missing; 9 = scan failed; 10 = planning failed; 11 = turn-over timed out; 12 = compare ambiguous."
  - name: stop_reason
    table: input
    address: 19
    type: u16
    access: r
    description: "Why the last cycle ended. Codes: 0 = none (running or never run); 1 = within tolerance; 2 = iteration budget spent; 3 = no progress for two iterations; 4 = operator stop; 5 = PLC stop; 6 = alarm or abort."
  - name: iteration
    table: input
    address: 20
    type: u16
    access: r
    description: "Iteration of the running (or last) cycle, from 0 (the first scan) up."
  - name: max_iterations
    table: input
    address: 21
    type: u16
    access: r
    description: "The cycle's iteration budget (cycle.max_iterations of the cell file)."
  - name: last_max_mm
    table: input
    address: 22
    type: f32
    unit: mm
    access: r
    description: "Maximum deviation of the plate from its design at the last compare."
  - name: last_rms_mm
    table: input
    address: 24
    type: f32
    unit: mm
    access: r
    description: "RMS deviation of the plate from its design at the last compare."
  - name: cycle_id
    table: input
    address: 26
    type: u32
    access: r
    description: "Id of the running (or last) cycle in hullformd's store (0 = none)."
  - name: job_id
    table: input
    address: 28
    type: u32
    access: r
    description: "Id of the heating job running (or last run) on the head."
  - name: pass_index
    table: input
    address: 30
    type: u16
    access: r
    description: "Index of the pass running (or last run) in job_id."
  - name: pass_count
    table: input
    address: 31
    type: u16
    access: r
    description: "Passes in job_id."
  - name: pass_fraction
    table: input
    address: 32
    type: f32
    access: r
    description: "Fraction of the running pass done, 0 to 1."
  - name: turn_over_request
    table: input
    address: 34
    type: u16
    access: r
    description: "Incremented by hullformd when the plate must be turned over (0 = never asked). The request is open while turn_over_done differs from it."
  - name: active_plate_id
    table: input
    address: 40
    type: ascii
    count: 16
    access: r
    description: "The plate the running (or last) cycle forms, ASCII, padded with NUL."
  # === PLC writes (coils)
  - name: heater_permission
    table: coil
    address: 0
    type: bool
    access: rw
    description: "1 while the PLC permits heating (cell closed, fume extraction on, the PLC's own checks). hullformd starts no pass without it; the PLC's hard-wired permission to the head is what actually enables the heater."
  - name: estop_ok
    table: coil
    address: 1
    type: bool
    access: rw
    description: "The PLC's mirror of the hard-wired e-stop chain: 1 = closed. 0 takes the cycle to Aborted (Clear, Reset and Start are then needed; a Reset never restarts)."
  - name: plate_present
    table: coil
    address: 2
    type: bool
    access: rw
    description: "1 while the bed's sensors see a plate. No scan or pass starts without it."
  # === hullformd writes (discrete inputs)
  - name: cycle_active
    table: discrete
    address: 0
    type: bool
    access: r
    description: "1 while a cycle runs (state Starting, Execute, Completing, Holding, Held or Unholding)."
  - name: heating_active
    table: discrete
    address: 1
    type: bool
    access: r
    description: "1 while hullformd has a pass running on the head."
  - name: alarm_active
    table: discrete
    address: 2
    type: bool
    access: r
    description: "1 while any alarm is latched (alarm_word not 0)."
