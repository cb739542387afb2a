# The cycle library: the prepared plate and the step on synthetic scans (geometry sampling,
# no plant), and the step driven with the plate plant as hullform-sim drives it.
hf_add_test(NAME cycle_step SRCS step_test.cpp DEPS hullform::cycle)
hf_add_test(NAME cycle_plant_loop SRCS plant_loop_test.cpp DEPS hullform::cycle hullform::plant)
hf_add_test(NAME cycle_stop_rules SRCS stop_rules_test.cpp DEPS hullform::cycle)
# What an iteration leaves behind (io/cycle_report/): the row, the table, the artifacts folder,
# and the cycle's page over the folders (one binary: the two share the sample plate's steps).
hf_add_test(NAME cycle_report SRCS report_test.cpp cycle_page_test.cpp DEPS hullform::cycle_report)
