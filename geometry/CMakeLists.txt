find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)

hf_add_library(NAME geometry
  SRCS
    src/bspline_basis.cpp
    src/bspline_curve.cpp
    src/bspline_surface.cpp
    src/bezier_patches.cpp
    src/footpoint.cpp
    src/deviation.cpp
    src/development.cpp
    src/geodesic_distance.cpp
    src/mid_surface.cpp
    src/surface_fit.cpp
    src/parameterisation.cpp
    src/parameter_correction.cpp
    src/smoothed_least_squares.cpp
    src/correspondence.cpp
    src/registration.cpp
    src/aligner.cpp
    src/banded_refinement.cpp
    src/coarse_to_fine.cpp
    src/dual_alignment.cpp
    src/icp_paper.cpp
    src/minimax_fit.cpp
    src/planar_hull.cpp
    src/point_to_plane.cpp
    src/pose_search.cpp
    src/pose_uncertainty.cpp
    src/robust_weights.cpp
    src/parallel.cpp
    src/sampling.cpp
  PUBLIC_DEPS hullform::core Eigen3::Eigen
  PRIVATE_DEPS Threads::Threads)
target_include_directories(hullform_geometry SYSTEM PRIVATE ${NANOFLANN_INCLUDE_DIR})
