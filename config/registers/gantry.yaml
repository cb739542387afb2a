# Register map of the scanner gantry (Modbus server; hullformd is the client). Addresses are
# 0-based PDU addresses. 32-bit values span two registers, high word first (word_order: big).
# Enumerations and bit words list their values after "Codes:" or "Bits:" in the description
# ("N = text; ..."): the drivers decode state, result and alarm texts from there.
#
# Commands: write the arguments, `command` and `command_seq` in ONE write (holding 10..29,
# command_seq last). The gantry acts once per change of command_seq (0 is never used) and
# echoes it in command_ack_seq with command_result / command_reason. A client that lost the
# link reads command_ack_seq first and resends only if it still shows the old sequence number.
#
# Scan transfer: after a scan (command 4) completes, scan_id changes and scan_ready is set. The
# points (cell frame, profile by profile) sit in pages of scan_points_per_page points. For each
# page k in 0 .. scan_page_count-1: write scan_page = k, read the page block (input 1000..2123,
# split into reads of at most 125 registers), check scan_page_echo = k and the page's CRC-32,
# and re-read only that page when it does not match. At the end the CRC-32 over all points must
# equal scan_crc32.
#
# CRC-32: IEEE 802.3 (zlib's crc32: reflected polynomial 0xEDB88320, initial value 0xFFFFFFFF,
# final XOR 0xFFFFFFFF) over each point's record in point order, the record being the
# registers of x, y, z (f32, in this map's word order) and the profile index (u16), each
# register as two bytes, high byte first: 14 bytes a point.
device: scanner-gantry
word_order: big
registers:
  # === Client writes (holding)
  - name: host_heartbeat
    table: holding
    address: 0
    type: u16
    access: rw
    description: "Incremented by the client every 100-250 ms (wraps at 65535). When it stays unchanged for watchdog_timeout_ms the gantry stops motion, ends a running scan and latches alarm bit 1."
  - name: watchdog_timeout_ms
    table: holding
    address: 1
    type: u16
    unit: ms
    access: rw
    description: "Comms watchdog on host_heartbeat, 100-10000 ms; power-on value 1000. Values outside the range are refused with exception 03."
  - name: move_x_mm
    table: holding
    address: 10
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 3 (move): target X of the scanner head in the cell frame."
  - name: move_y_mm
    table: holding
    address: 12
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 3 (move): target Y in the cell frame."
  - name: move_speed_mm_s
    table: holding
    address: 14
    type: f32
    unit: mm/s
    access: rw
    description: "Argument of command 3 (move): travel speed; 0 means the gantry's rapid speed."
  - name: scan_x0_mm
    table: holding
    address: 16
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): lower X of the scanned area in the cell frame."
  - name: scan_y0_mm
    table: holding
    address: 18
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): lower Y of the scanned area."
  - name: scan_x1_mm
    table: holding
    address: 20
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): upper X of the scanned area (greater than scan_x0_mm)."
  - name: scan_y1_mm
    table: holding
    address: 22
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): upper Y of the scanned area (greater than scan_y0_mm)."
  - name: scan_line_spacing_mm
    table: holding
    address: 24
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): distance between profiles (profiles run along X, stepped along Y, as the bed's scanner runs)."
  - name: scan_point_spacing_mm
    table: holding
    address: 26
    type: f32
    unit: mm
    access: rw
    description: "Argument of command 4 (scan): distance between points along a profile (along X)."
  - name: command
    table: holding
    address: 28
    type: u16
    access: rw
    description: "Command code, acted on when command_seq changes. Codes: 1 = reset (clear latched alarms whose cause is gone); 2 = home; 3 = move to move_x_mm, move_y_mm; 4 = scan the area scan_x0..x1, scan_y0..y1 at the spacings; 5 = stop (controlled stop of motion or scan); 6 = park (move to the park position clear of the bed)."
  - name: command_seq
    table: holding
    address: 29
    type: u16
    access: rw
    description: "Sequence number of the command, written last (in the same write as command). A new value (not 0) makes the gantry act once; the same value again does nothing."
  - name: scan_page
    table: holding
    address: 40
    type: u16
    access: rw
    description: "Page select of the scan buffer: the page (0 .. scan_page_count-1) the input registers 1000..2123 show. A page beyond the scan shows scan_page_points = 0."
  # === Identity and handshake (input)
  - name: device_name
    table: input
    address: 0
    type: ascii
    count: 8
    access: r
    description: "Device name, ASCII, two characters a register (high byte first), padded with NUL: scanner-gantry."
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
    description: "Incremented by the gantry every 100 ms (wraps): a value that stops changing means the gantry's controller hangs."
  - name: command_ack_seq
    table: input
    address: 11
    type: u16
    access: r
    description: "Echo of the last command_seq the gantry acted on (accepted or refused); 0 after power-on."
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
    description: "Why the command in command_ack_seq was refused or failed. Codes: 0 = none; 1 = unknown command; 2 = not allowed in this state; 3 = argument out of range; 4 = e-stop; 5 = alarm latched; 6 = not homed; 11 = stopped by command; 12 = host heartbeat lost."
  - name: state
    table: input
    address: 14
    type: u16
    access: r
    description: "Gantry state. Codes: 0 = power on, not homed; 1 = idle; 2 = homing; 3 = moving; 4 = scanning; 5 = stopping; 6 = alarm (latched, needs reset); 7 = e-stop."
  - name: status_word
    table: input
    address: 15
    type: u16
    access: r
    description: "Live status bits. Bits: 0 = homed; 1 = busy (a command runs); 2 = scan data ready; 3 = e-stop chain closed; 4 = alarm active; 5 = host heartbeat fresh."
  - name: alarm_word
    table: input
    address: 16
    type: u16
    access: r
    description: "Latched alarms, cleared only by command 1 (reset) once the cause is gone. Bits: 0 = e-stop; 1 = host heartbeat lost; 2 = axis drive fault; 3 = limit switch; 4 = scanner fault; 5 = target outside travel."
  - name: alarm_first_out
    table: input
    address: 17
    type: u16
    access: r
    description: "First alarm latched since the last reset, as its bit number + 1 (0 = none). Codes: 0 = none; 1 = e-stop; 2 = host heartbeat lost; 3 = axis drive fault; 4 = limit switch; 5 = scanner fault; 6 = target outside travel."
  - name: position_x_mm
    table: input
    address: 18
    type: f32
    unit: mm
    access: r
    description: "Scanner head X in the cell frame."
  - name: position_y_mm
    table: input
    address: 20
    type: f32
    unit: mm
    access: r
    description: "Scanner head Y in the cell frame."
  - name: scan_progress
    table: input
    address: 22
    type: f32
    access: r
    description: "Fraction of the running scan done, 0 to 1 (1 when the last scan is complete)."
  # === Scan result (input)
  - name: scan_id
    table: input
    address: 24
    type: u16
    access: r
    description: "Number of scans completed since power-on (wraps; 0 = none). Changes when a new scan is complete and its pages are ready."
  - name: scan_point_count
    table: input
    address: 25
    type: u32
    access: r
    description: "Points in the last complete scan."
  - name: scan_profile_count
    table: input
    address: 27
    type: u16
    access: r
    description: "Profiles in the last complete scan (profile indices run 0 .. count-1)."
  - name: scan_page_count
    table: input
    address: 28
    type: u16
    access: r
    description: "Pages holding the last scan: ceil(scan_point_count / scan_points_per_page)."
  - name: scan_points_per_page
    table: input
    address: 29
    type: u16
    access: r
    description: "Points a full page holds (160): every page but the last is full."
  - name: scan_crc32
    table: input
    address: 30
    type: u32
    access: r
    description: "CRC-32 of all points of the last scan, in point order (see the file header for the record)."
  # === Scan page buffer (input), the page chosen by scan_page
  - name: scan_page_echo
    table: input
    address: 1000
    type: u16
    access: r
    description: "The page the buffer holds: equal to scan_page once the page is loaded. Read it with the page; a mismatch means a stale page."
  - name: scan_page_points
    table: input
    address: 1001
    type: u16
    access: r
    description: "Valid points on this page (0 .. scan_points_per_page); entries beyond are 0."
  - name: scan_page_crc32
    table: input
    address: 1002
    type: u32
    access: r
    description: "CRC-32 of this page's valid points (same record as scan_crc32): a page that does not match is read again."
  - name: scan_page_xyz_mm
    table: input
    address: 1004
    type: f32
    count: 480
    unit: mm
    access: r
    description: "Point coordinates of the page in the cell frame, x, y, z of point 0, then of point 1, ... (160 points); z is the top face."
  - name: scan_page_profile
    table: input
    address: 1964
    type: u16
    count: 160
    access: r
    description: "Profile index of each point of the page, in the same order as scan_page_xyz_mm."
  # === Bits (discrete inputs)
  - name: estop_ok
    table: discrete
    address: 0
    type: bool
    access: r
    description: "1 while the gantry's e-stop chain is closed; 0 = e-stop (motion off, alarm bit 0 latched)."
  - name: homed
    table: discrete
    address: 1
    type: bool
    access: r
    description: "1 once homing completed since power-on."
  - name: busy
    table: discrete
    address: 2
    type: bool
    access: r
    description: "1 while a command runs (homing, moving, scanning, stopping)."
  - name: scan_ready
    table: discrete
    address: 3
    type: bool
    access: r
    description: "1 while the page buffer holds a complete scan (scan_id); 0 during a scan."
  - name: alarm_active
    table: discrete
    address: 4
    type: bool
    access: r
    description: "1 while any alarm is latched (alarm_word not 0)."
