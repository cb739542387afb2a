# io tests: surface files (YAML, IGES, STEP), OpenCASCADE conversion, point files.
hf_add_test(NAME io_surface_yaml SRCS surface_yaml_test.cpp DEPS hullform::io)
hf_add_test(NAME io_surface_cad SRCS surface_cad_test.cpp
  DEPS hullform::io TKXSBase TKSTEP TKSTEPBase TKBRep TKTopAlgo TKGeomBase)
hf_add_test(NAME io_occt_surface SRCS occt_surface_test.cpp DEPS hullform::io TKGeomBase)
hf_add_test(NAME io_points SRCS point_text_test.cpp point_ply_test.cpp DEPS hullform::io)
