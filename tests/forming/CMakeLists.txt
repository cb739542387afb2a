# forming tests: the process model against the research note's table, strain analysis on
# exact shapes, the planner on shapes with known answers, and calibration over synthetic
# rounds. Grids are built from closed-form shapes (grids.hpp).
hf_add_test(NAME forming_process_model SRCS process_model_test.cpp DEPS hullform::forming)
hf_add_test(NAME forming_strain SRCS strain_test.cpp DEPS hullform::forming)
hf_add_test(NAME forming_planner SRCS planner_test.cpp DEPS hullform::forming)
hf_add_test(NAME forming_calibration SRCS calibration_test.cpp DEPS hullform::forming)
hf_add_test(NAME forming_response SRCS response_test.cpp DEPS hullform::forming)
