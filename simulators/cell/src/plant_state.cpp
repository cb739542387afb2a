#include "hullform/sim_cell/plant_state.hpp"

#include <fstream>
#include <string>
#include <vector>

namespace hullform::sim_cell {
namespace {

using plant::Vec3;

// The face the design describes, sampled densely enough that a test can measure against it:
// every triangle split into n x n, a point at each centroid.
std::vector<Vec3> design_face_points(const plant::Plant& plant) {
  const auto& mid = plant.vertices_cell();
  const auto normals = plant.up_normals_cell();
  const double side = plant.initial_face_up() ? 0.5 : -0.5;
  std::vector<Vec3> face(mid.size());
  for (std::size_t i = 0; i < mid.size(); ++i)
    face[i] = mid[i] + side * plant.options().thickness_mm * normals[i];
  const auto& tris = plant.triangles();
  int n = 1;
  while (static_cast<double>(tris.size()) * n * n + static_cast<double>(face.size()) < 10000) ++n;
  std::vector<Vec3> points = face;
  for (const auto& t : tris) {
    const Vec3 a = face[t[0]], b = face[t[1]], c = face[t[2]];
    for (int i = 0; i < n; ++i) {
      for (int j = 0; i + j < n; ++j) {
        // Upward and downward sub-triangles of the n x n split.
        const double u = (i + 1.0 / 3.0) / n, v = (j + 1.0 / 3.0) / n;
        points.push_back(a + u * (b - a) + v * (c - a));
        if (i + j + 1 < n) {
          const double u2 = (i + 2.0 / 3.0) / n, v2 = (j + 2.0 / 3.0) / n;
          points.push_back(a + u2 * (b - a) + v2 * (c - a));
        }
      }
    }
  }
  return points;
}

// Writes `write(stream)` to dir/name through a temporary file.
template <typename Write>
Result<void> write_file(const std::filesystem::path& dir, const std::string& name, Write write) {
  const auto tmp = dir / (name + ".tmp");
  {
    std::ofstream out(tmp);
    if (!out) return make_error(ErrorCode::IoError, "cannot write " + tmp.string());
    write(out);
    if (!out) return make_error(ErrorCode::IoError, "cannot write " + tmp.string());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, dir / name, ec);
  if (ec) return make_error(ErrorCode::IoError, "cannot write " + (dir / name).string());
  return {};
}

}  // namespace

Result<void> write_plant_state(const std::filesystem::path& dir, const plant::Plant& plant,
                               const nlohmann::ordered_json& fields) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  const auto points = design_face_points(plant);
  auto written = write_file(dir, "plate.ply", [&](std::ofstream& ply) {
    ply << "ply\nformat ascii 1.0\ncomment the design face, cell frame, mm\nelement vertex "
        << points.size()
        << "\nproperty double x\nproperty double y\nproperty double z\nend_header\n";
    ply.precision(12);
    for (const auto& p : points) ply << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  });
  if (!written) return written;
  const auto& vertices = plant.vertices_cell();
  const auto& triangles = plant.triangles();
  written = write_file(dir, "mesh.ply", [&](std::ofstream& ply) {
    ply << "ply\nformat ascii 1.0\ncomment the plant's mid-surface, cell frame, mm\nelement vertex "
        << vertices.size()
        << "\nproperty double x\nproperty double y\nproperty double z\nelement face "
        << triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
    ply.precision(17);
    for (const auto& p : vertices) ply << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
    for (const auto& t : triangles) ply << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
  });
  if (!written) return written;
  nlohmann::ordered_json state;
  state["passes_run"] = plant.passes_run();
  for (const auto& [key, value] : fields.items()) state[key] = value;
  state["vertices"] = vertices.size();
  const Eigen::Matrix4d m = plant.cell_from_plate().matrix();
  auto rows = nlohmann::ordered_json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  state["cell_from_plate"] = rows;
  return write_file(dir, "state.json", [&](std::ofstream& out) { out << state.dump(2) << '\n'; });
}

}  // namespace hullform::sim_cell
