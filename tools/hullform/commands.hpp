#pragma once
// The subcommands of `hullform`, each a function from parsed options to an exit status.
// Exit status: 0 done, 1 the input could not be used (message on stderr), 2 bad usage.

#include <array>
#include <cstdint>
#include <optional>
#include <string>

namespace hullform::tools {

inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 1;
inline constexpr int kExitUsage = 2;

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

}  // namespace hullform::tools
