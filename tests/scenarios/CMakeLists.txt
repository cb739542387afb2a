# Scenario tests: the real hullformd against `hullform-sim serve` on loopback, judged by the
# simulator's event log and plate (tests/scenarios/harness.py). Run by Debian's python3.
set(scenario_deps hullformd hullformctl hullform-sim hullform)
set(scenario_dir ${CMAKE_CURRENT_SOURCE_DIR})

function(hf_scenario NAME SCRIPT)
  add_test(NAME scenario_${NAME}
    COMMAND /usr/bin/python3 ${scenario_dir}/${SCRIPT} ${CMAKE_BINARY_DIR} ${ARGN})
  set_tests_properties(scenario_${NAME} PROPERTIES TIMEOUT 600 LABELS scenario
    ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
endfunction()

hf_scenario(001_sample_plate_to_tolerance 001-plate-to-tolerance/test.py sample-plate)
hf_scenario(002_saddle_to_tolerance 001-plate-to-tolerance/test.py saddle)
hf_scenario(003_foreign_plc_start_and_hold 003-foreign-plc-start-and-hold/test.py)
foreach(phase scanning comparing planning heating turning-over)
  foreach(action drop_connection freeze delay_replies exception corrupt_transaction_id alarm
                 estop power_cycle move_plate)
    hf_scenario(004_fault_${action}_at_${phase} 004-faults-at-every-phase/test.py ${action}
      ${phase})
  endforeach()
endforeach()
foreach(phase journalled commanded running done)
  hf_scenario(005_kill_9_when_${phase} 005-kill-9-at-each-pass-phase/test.py ${phase})
endforeach()
hf_scenario(006_sigterm_mid_pass 006-sigterm-mid-pass/test.py)
hf_scenario(007_operator_permission 007-operator-permission/test.py)
hf_scenario(008_ambiguous_compare_holds 008-ambiguous-compare-holds/test.py)
hf_scenario(009_systemd_notify 009-systemd-notify/test.py)
hf_scenario(010_systemd_run 010-systemd-run/test.py)
# Skipped (77) with the reason where systemd is not PID 1 or the test is not root.
set_tests_properties(scenario_010_systemd_run PROPERTIES SKIP_RETURN_CODE 77)
