# io tests: surface files (YAML, IGES, STEP), OpenCASCADE conversion, point files.
hf_add_test(NAME io_surface_yaml SRCS surface_yaml_test.cpp DEPS hullform::io)
# White-box tests of private pieces of hullform_io (hullform::io_private: io/src and
# OpenCASCADE's headers): the OpenCASCADE conversion, and the forked child the surface tests
# also use to run OpenCASCADE's IGES and STEP writers out of process.
hf_add_test(NAME io_surface_cad SRCS surface_cad_test.cpp
  DEPS hullform::io_private TKXSBase TKSTEP TKSTEPBase TKIGES TKBRep TKTopAlgo TKGeomBase)
hf_add_test(NAME io_occt_surface SRCS occt_surface_test.cpp DEPS hullform::io_private TKGeomBase)
hf_add_test(NAME io_child_process SRCS child_process_test.cpp DEPS hullform::io_private)
hf_add_test(NAME io_points SRCS point_text_test.cpp point_ply_test.cpp DEPS hullform::io)
# The compare report (SVG maps, CSV, JSON, HTML).
hf_add_test(NAME io_compare_report SRCS compare_report_test.cpp html_text_test.cpp
  DEPS hullform::io)
# The mapping CSV between `hullform map` and `hullform plan`.
hf_add_test(NAME io_mapping_file SRCS mapping_file_test.cpp DEPS hullform::io)
# Heating jobs (JSON) and process-model constants (YAML), the forming files.
hf_add_test(NAME io_forming_files SRCS job_file_test.cpp process_model_file_test.cpp
  DEPS hullform::io)
