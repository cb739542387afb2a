#pragma once
// The subcommands of `hullform`, each a function from parsed options to an exit status.
// Exit status: 0 done, 1 the input could not be used (message on stderr), 2 bad usage.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace hullform::tools {

inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 1;
inline constexpr int kExitUsage = 2;

/// Parameter of node k of n, uniform over [lo, hi] with both ends: the node layout of
/// hullform develop and map (and of geometry::develop), which hullform plan checks a map by.
inline double node_parameter(double lo, double hi, int k, int n) {
  return k == n - 1 ? hi : lo + (hi - lo) * k / (n - 1);
}

struct InfoOptions {
  std::string surface_file;
  int surface_index = 0;
  bool json = false;
};
int run_info(const InfoOptions& options);

struct ProjectOptions {
  std::string surface_file;
  std::string points_file;
  int surface_index = 0;
  bool summary = false;
  int threads = 0;
  std::string out_file;  ///< empty: stdout
};
int run_project(const ProjectOptions& options);

struct ExtractOptions {
  std::string hull_file;
  int surface_index = 0;
  std::array<double, 2> u_window{0.0, 1.0};  ///< normalised to [0, 1]
  std::array<double, 2> v_window{0.0, 1.0};
  std::string out_file;
};
int run_extract(const ExtractOptions& options);

struct SampleCommandOptions {
  std::string surface_file;
  int surface_index = 0;
  std::size_t count = 1433;
  double noise_mm = 0.0;
  std::uint64_t seed = 1;
  std::array<double, 3> rotate_deg{0, 0, 0};
  std::array<double, 3> translate_mm{0, 0, 0};
  bool grid = false;
  std::string out_file;
};
int run_sample(const SampleCommandOptions& options);

struct CompareOptions {
  std::string design_file;
  std::string scan_file;
  int surface_index = 0;
  std::string method = "point-to-plane";
  std::string robust = "trim";
  double trim_fraction = 0.95;
  double reweight_sigmas = 3.0;  ///< --robust trim's reweighting gate; 0 = none
  double edge_weight = 1.0;
  double edge_band_mm = 50.0;
  double tolerance_mm = 10.0;
  double noise_mm = 0.0;  ///< 0: estimate from the residuals
  std::string hint_file;  ///< JSON with a 4x4 row-major cell_from_design (optional)
  std::string report_dir;
  std::vector<double> frame_lines;
  int frame_line_count = 5;
  bool json = false;
  int threads = 0;
};
int run_compare(const CompareOptions& options);

struct DevelopOptions {
  std::string design_file;
  int surface_index = 0;
  std::array<int, 2> nodes{30, 30};  ///< rows (along u) x cols (along v)
  std::string out_file;              ///< RB, native YAML
  std::string map_file;              ///< optional node map CSV
  double thickness_mm = 0.0;         ///< > 0: develop the plate's mid-surface
  int threads = 0;
};
int run_develop(const DevelopOptions& options);

struct FitOptions {
  std::string scan_file;
  std::array<int, 2> ctrl{0, 0};
  int degree = 3;
  std::string parameterization = "auto";
  std::string knots_like_file;  ///< reuse this surface's knots (and degrees)
  std::string base_file;        ///< base surface for base-surface parameterisation
  std::string out_file;
  int threads = 0;
};
int run_fit(const FitOptions& options);

struct MapOptions {
  std::string design_file;
  std::string developed_file;
  std::string scan_file;
  std::string measured_file;  ///< RD in the scan's frame; empty: fit it
  int surface_index = 0;
  std::array<int, 2> nodes{30, 30};
  std::array<int, 2> ctrl{0, 0};  ///< RD's net when fitted; 0 = the design's
  std::string out_file;
  std::string side_up = "auto";  ///< auto | design | other: which face of the design is up
  int threads = 0;
};
int run_map(const MapOptions& options);

struct PlanCommandOptions {
  std::string design_file;
  std::string map_file;
  std::string model_file;      ///< empty: the research note's starting constants
  std::string placement_file;  ///< empty: the plate frame is the cell frame
  std::string out_file;
  std::string plate_id;  ///< empty: the design file's stem
  int surface_index = 0;
  double thickness_mm = 29.0;  ///< the paper's sample plate
  double gain = 0.9;
  double power_kw = 0.0;  ///< 0: the machine's maximum
  /// Which face the scan saw: "auto" (the placement's: the design's bottom face when the
  /// plate's Z points down in the cell), "top" (the face the design describes) or "bottom".
  std::string scanned_face = "auto";
};
int run_plan(const PlanCommandOptions& options);

struct RegistersOptions {
  std::string map_file;
  bool markdown = false;  ///< the README's table
  bool json = false;
};
int run_registers(const RegistersOptions& options);

}  // namespace hullform::tools

namespace hullform::tools {

struct DeviceReadOptions {
  std::string cell_file;
  std::string device;  ///< gantry | head
  std::vector<std::string> overrides;
  bool json = false;
};
int run_device_read(const DeviceReadOptions& options);

struct DeviceScanOptions {
  std::string cell_file;
  std::vector<std::string> overrides;
  std::string out_file;
  std::array<double, 4> area{0, -1500, 3000, 1500};  ///< X0, Y0, X1, Y1 in the cell frame
  double spacing_mm = 20;
};
int run_device_scan(const DeviceScanOptions& options);

struct DeviceRunJobOptions {
  std::string cell_file;
  std::string job_file;
  std::vector<std::string> overrides;
  std::uint32_t job_id = 1;
  bool confirm = false;
};
int run_device_run_job(const DeviceRunJobOptions& options);

}  // namespace hullform::tools
