/// \file
/// bench/mapping: the mapping data for the next heating (issue 4) on the sample plate, timed,
/// with the error against the true plate wherever there is one. Sections, one function each:
///   fit   the measured surface RD from 1433 and 1,000,000 points (organised profiles and
///         scattered, sigma 0.5 mm) into the plate's own 6 x 6 layout and into a 30 x 30 net,
///         with OpenCASCADE's smoothing approximation (GeomAPI_PointsToBSplineSurface with
///         weights) on the same gridded points beside it.
/// (The development of the design and the correspondences join as further sections.)
///
/// "true max/rms" is the distance between RD and the true plate along the normal, the larger
/// of RD's grid on the plate and the plate's grid on RD (100 x 100 each); "edge" is what is
/// left along the surface, i.e. how far RD's outline is from the plate's. Times are best of
/// --runs (default 3) on all cores; the machine's load shows in them.
///
/// Usage: mapping [--quick] [--runs N] [--occt-budget S] [SURFACE.yaml]
///   --quick         1433 points only
///   --occt-budget   OpenCASCADE's approximation runs on 10^6 points only if its time on
///                   10^5 points, scaled by n^1.5 (as it grows from 10^4 to 10^5), fits in S
///                   seconds (default 300; on 10^6 points it took 17 min on this loaded
///                   machine)

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <GeomAPI_PointsToBSplineSurface.hxx>
#include <Geom_BSplineSurface.hxx>
#include <Standard_Failure.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <gp_Pnt.hxx>

#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/geometry/surface_fit.hpp"
#include "hullform/io/occt_surface.hpp"
#include "hullform/io/surface_file.hpp"

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::Footpoint;
using hullform::geometry::FootpointSolver;
using hullform::geometry::ParamDomain;
using hullform::geometry::SurfaceFitOptions;
using hullform::geometry::Vec3;

constexpr double kSigmaMm = 0.5;
constexpr std::uint64_t kSeed = 2007;

struct Settings {
  bool quick = false;
  int runs = 3;
  double occt_budget_s = 300;
  std::string surface_file;
};

// === The table every section prints into

struct Row {
  std::string section;
  std::string method;
  std::string data;  // "profiles" or "scattered"
  std::size_t points = 0;
  std::string layout;
  double ms = 0;
  std::string iterations;
  double residual_rms_mm = 0;
  double true_max_mm = 0;
  double true_rms_mm = 0;
  double edge_mm = 0;
  std::string note;
  bool measured = true;  // false: only the method, data and note are printed
};

class Table {
 public:
  void add(Row row) { rows_.push_back(std::move(row)); }

  void print() const {
    std::printf("%-8s %-22s %-9s %9s %-10s %10s %4s %9s %9s %9s %8s  %s\n", "section", "method",
                "data", "points", "layout", "ms", "it", "res rms", "true max", "true rms", "edge",
                "note");
    for (const Row& r : rows_) {
      if (!r.measured) {
        std::printf("%-8s %-22s %-9s %9zu %-10s %10s %4s %9s %9s %9s %8s  %s\n", r.section.c_str(),
                    r.method.c_str(), r.data.c_str(), r.points, "-", "-", "-", "-", "-", "-", "-",
                    r.note.c_str());
        continue;
      }
      std::printf("%-8s %-22s %-9s %9zu %-10s %10.1f %4s %9.4f %9.4f %9.4f %8.3f  %s\n",
                  r.section.c_str(), r.method.c_str(), r.data.c_str(), r.points, r.layout.c_str(),
                  r.ms, r.iterations.c_str(), r.residual_rms_mm, r.true_max_mm, r.true_rms_mm,
                  r.edge_mm, r.note.c_str());
    }
  }

 private:
  std::vector<Row> rows_;
};

// === Measures

double best_ms(int runs, const std::function<void()>& work) {
  double best = 1e300;
  for (int r = 0; r < runs; ++r) {
    const auto start = std::chrono::steady_clock::now();
    work();
    best = std::min(
        best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                  .count());
  }
  return best;
}

struct Deviation {
  double max_mm = 0;
  double rms_mm = 0;
  double edge_mm = 0;
};

// `from`'s grid on `onto`: the part along the normal at the footpoint, and along the surface.
Deviation deviation(const BSplineSurface& from, const BSplineSurface& onto) {
  constexpr int kGrid = 100;
  const FootpointSolver solver(onto);
  const ParamDomain d = from.domain();
  Deviation out;
  double sum = 0;
  for (int i = 0; i <= kGrid; ++i) {
    for (int j = 0; j <= kGrid; ++j) {
      const Vec3 p = from.point(d.u_min + (d.u_max - d.u_min) * i / kGrid,
                                d.v_min + (d.v_max - d.v_min) * j / kGrid);
      const Footpoint fp = solver.project(p);
      const Vec3 r = p - fp.point;
      const double normal = std::abs(r.dot(fp.normal));
      out.max_mm = std::max(out.max_mm, normal);
      out.edge_mm = std::max(out.edge_mm, (r - r.dot(fp.normal) * fp.normal).norm());
      sum += normal * normal;
    }
  }
  out.rms_mm = std::sqrt(sum / ((kGrid + 1.0) * (kGrid + 1.0)));
  return out;
}

Deviation against_truth(const BSplineSurface& fitted, const BSplineSurface& truth) {
  const Deviation a = deviation(fitted, truth);
  const Deviation b = deviation(truth, fitted);
  return {std::max(a.max_mm, b.max_mm), std::max(a.rms_mm, b.rms_mm),
          std::max(a.edge_mm, b.edge_mm)};
}

// === Data

struct Scan {
  std::vector<Vec3> points;
  int rows = 0;  // profiles (organised scans), else 0
  int cols = 0;
};

Scan scan_of(const BSplineSurface& plate, std::size_t count, bool profiles) {
  hullform::geometry::SampleOptions o;
  o.count = count;
  o.grid = profiles;
  o.noise_sigma_mm = kSigmaMm;
  o.seed = kSeed;
  Scan scan;
  const auto samples = hullform::geometry::sample_surface(plate, o);
  for (const auto& s : samples) scan.points.push_back(s.point);
  if (profiles) {
    std::size_t cols = 1;
    while (cols < samples.size() && samples[cols].u == samples[0].u) ++cols;
    scan.cols = static_cast<int>(cols);
    scan.rows = static_cast<int>(samples.size() / cols);
  }
  return scan;
}

// === Section: fit

void fit_row(const Settings& settings, const BSplineSurface& plate, const Scan& scan,
             const std::string& data, const SurfaceFitOptions& options, const std::string& layout,
             Table& table) {
  std::optional<hullform::geometry::SurfaceFitResult> result;
  const double ms = best_ms(settings.runs, [&] {
    auto fit = hullform::geometry::fit_surface(scan.points, options);
    if (fit) result = std::move(*fit);
  });
  Row row{"fit", "hullform fit_surface", data, scan.points.size(), layout, ms, "", 0, 0, 0, 0, ""};
  if (!result) {
    row.note = "FAILED: " + hullform::geometry::fit_surface(scan.points, options).error().message;
    row.measured = false;
    table.add(row);
    return;
  }
  const Deviation e = against_truth(result->surface, plate);
  row.iterations = std::to_string(result->iterations);
  row.residual_rms_mm = result->rms_mm;
  row.true_max_mm = e.max_mm;
  row.true_rms_mm = e.rms_mm;
  row.edge_mm = e.edge_mm;
  row.note = std::string(to_string(result->used)) +
             (result->profiles > 0 ? ", " + std::to_string(result->profiles) + " profiles" : "");
  table.add(row);
}

// OpenCASCADE's smoothing approximation on the organised scan's grid of points. Returns the
// time taken (ms), or nothing when it fails.
std::optional<double> occt_row(const BSplineSurface& plate, const Scan& scan, Table& table) {
  TColgp_Array2OfPnt grid(1, scan.rows, 1, scan.cols);
  for (int i = 0; i < scan.rows; ++i) {
    for (int j = 0; j < scan.cols; ++j) {
      const Vec3& p = scan.points[static_cast<std::size_t>(i * scan.cols + j)];
      grid.SetValue(i + 1, j + 1, gp_Pnt(p.x(), p.y(), p.z()));
    }
  }
  // Weights of the length, curvature and torsion criteria; degree up to 8 (OCCT's default),
  // C2, 3D tolerance 1e-3 mm.
  constexpr double kWeightLength = 1e-3;
  constexpr double kWeightCurvature = 1e-6;
  constexpr double kWeightTorsion = 1e-9;
  Row row{"fit",      "OCCT PointsToBSpline",
          "profiles", scan.points.size(),
          "",         0,
          "",         0,
          0,          0,
          0,          "smoothing weights 1e-3/1e-6/1e-9, DegMax 8"};
  opencascade::handle<Geom_BSplineSurface> surface;
  const auto start = std::chrono::steady_clock::now();
  try {
    GeomAPI_PointsToBSplineSurface approximation;
    approximation.Init(grid, kWeightLength, kWeightCurvature, kWeightTorsion, 8, GeomAbs_C2, 1e-3);
    if (approximation.IsDone()) surface = approximation.Surface();
  } catch (const Standard_Failure& failure) {
    row.note = std::string("FAILED: ") + failure.GetMessageString();
  }
  row.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (surface.IsNull()) {
    if (row.note.rfind("FAILED", 0) != 0) row.note = "FAILED: not done";
    row.measured = false;
    table.add(row);
    return std::nullopt;
  }
  const BSplineSurface fitted = hullform::io::from_occt(*surface);
  const Deviation e = against_truth(fitted, plate);
  row.layout = std::to_string(fitted.count_u()) + "x" + std::to_string(fitted.count_v()) + " p" +
               std::to_string(fitted.degree_u());
  row.true_max_mm = e.max_mm;
  row.true_rms_mm = e.rms_mm;
  row.edge_mm = e.edge_mm;
  // Its residual, as hullform's: exact footpoints of every point.
  const FootpointSolver solver(fitted);
  double sum = 0;
  for (const Vec3& p : scan.points) sum += std::pow(solver.project(p).distance_mm, 2);
  row.residual_rms_mm = std::sqrt(sum / static_cast<double>(scan.points.size()));
  table.add(row);
  return row.ms;
}

void fit_section(const Settings& settings, const BSplineSurface& plate, Table& table) {
  SurfaceFitOptions own = SurfaceFitOptions::like(plate);
  SurfaceFitOptions fine;
  fine.ctrl_u = fine.ctrl_v = 30;
  std::vector<std::size_t> counts{1433};
  if (!settings.quick) counts.push_back(1'000'000);
  std::optional<double> occt_probe_ms;
  constexpr std::size_t kProbePoints = 100'000;
  for (const std::size_t count : counts) {
    for (const bool profiles : {true, false}) {
      const Scan scan = scan_of(plate, count, profiles);
      const std::string data = profiles ? "profiles" : "scattered";
      fit_row(settings, plate, scan, data, own, "6x6 own", table);
      fit_row(settings, plate, scan, data, fine, "30x30", table);
      if (!profiles) continue;
      // OpenCASCADE on 10^6 points takes many minutes: its time on a 10^5 grid decides.
      if (count > kProbePoints) {
        if (!occt_probe_ms)
          occt_probe_ms = occt_row(plate, scan_of(plate, kProbePoints, true), table);
        const double expected_s =
            occt_probe_ms.value_or(1e300) / 1000 *
            std::pow(static_cast<double>(count) / static_cast<double>(kProbePoints), 1.5);
        if (expected_s > settings.occt_budget_s) {
          Row skipped{"fit",      "OCCT PointsToBSpline",
                      "profiles", scan.points.size(),
                      "",         0,
                      "",         0,
                      0,          0,
                      0,          "",
                      false};
          skipped.note = "skipped: ~" + std::to_string(static_cast<int>(expected_s)) +
                         " s expected from 10^5 points, over --occt-budget";
          table.add(skipped);
          continue;
        }
      }
      occt_row(plate, scan, table);
    }
  }
}

// === Sections to come (the lead adds them): development of the design at 50 x 50 nodes,
// 10,000 correspondences. Each is a function (const Settings&, const BSplineSurface&, Table&).

Settings parse(int argc, char** argv) {
  Settings s;
  s.surface_file = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--quick") {
      s.quick = true;
    } else if (arg == "--runs" && i + 1 < argc) {
      s.runs = std::max(1, std::stoi(argv[++i]));
    } else if (arg == "--occt-budget" && i + 1 < argc) {
      s.occt_budget_s = std::stod(argv[++i]);
    } else {
      s.surface_file = arg;
    }
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const Settings settings = parse(argc, argv);
  auto plate = hullform::io::read_surface(settings.surface_file);
  if (!plate) {
    std::fprintf(stderr, "bench/mapping: %s\n", plate.error().message.c_str());
    return 1;
  }
  std::printf("bench/mapping: %s, scans sigma %.1f mm (seed %llu), best of %d runs\n",
              settings.surface_file.c_str(), kSigmaMm, static_cast<unsigned long long>(kSeed),
              settings.runs);
  Table table;
  fit_section(settings, plate->surface, table);
  table.print();
  return 0;
}
