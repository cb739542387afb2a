/// \file
/// bench/mapping: the mapping data for the next heating on the sample plate, timed,
/// with the error against the true plate wherever there is one. Sections, one function each:
///   fit       the measured surface RD from 1433 and 1,000,000 points (organised profiles and
///             scattered, sigma 0.5 mm) into the plate's own 6 x 6 layout and into a 30 x 30
///             net, with OpenCASCADE's smoothing approximation (GeomAPI_PointsToBSplineSurface
///             with weights) on the same gridded points beside it.
///   accuracy  the fit's error against the true plate over --seeds noise draws (median in the
///             columns, worst in the note) of 1433 and 1,000,000 scattered points, 6 x 6 layout,
///             beside the plain least-squares fit of the same points on their true (u, v): the
///             noise floor of the layout (what the data alone fix; fit_surface adds a prior).
///   develop   the design developed at 50 x 50 nodes (strain of development; no peer: OCCT has
///             no developer), and at 100 x 100 for the node pairs of `map`.
///   map       10,000 correspondences (100 x 100 node pairs a on RA placed above RB, b on RB)
///             on RD fitted to 1433 points of the placed RA, and on RA half formed (its heights
///             above RB's plane halved); case counts.
///
/// "cpu ms" is the process's CPU time (all threads) of the run that was fastest in CPU time, for
/// the fit rows: on this shared 2-core machine the wall time shows the other processes' load
/// as much as the fit's, its CPU time much less.
///
/// "true max/rms" is the distance between RD and the true plate along the normal, the larger
/// of RD's grid on the plate and the plate's grid on RD (100 x 100 each); "edge" is what is
/// left along the surface, i.e. how far RD's outline is from the plate's. Times are best of
/// --runs (default 3) on all cores (accuracy: the median of single runs); the machine's load
/// shows in them. Targets: fit of 10^6 points <= 1 s, development <= 0.5 s, 10,000
/// correspondences <= 10 ms; from 1433 scattered points true max <= 0.7 mm and RMS <= 0.1 mm,
/// from 10^6 true max <= 0.02 mm.
///
/// Usage: mapping [--quick] [--runs N] [--seeds N] [--occt-budget S] [--sections LIST]
///                [SURFACE.yaml]
///   --quick         1433 points only
///   --sections      comma-separated sections to run: fit,accuracy,develop,map (default all)
///   --seeds         noise draws of the accuracy section (default 20)
///   --occt-budget   OpenCASCADE's approximation runs on 10^6 points only if its time on
///                   10^5 points, scaled by n^1.5 (as it grows from 10^4 to 10^5), fits in S
///                   seconds (default 300; on 10^6 points it took 17 min on this loaded
///                   machine)

#include <GeomAPI_PointsToBSplineSurface.hxx>
#include <Geom_BSplineSurface.hxx>
#include <Standard_Failure.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <functional>
#include <gp_Pnt.hxx>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "hullform/geometry/correspondence.hpp"
#include "hullform/geometry/development.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/geometry/sampling.hpp"
#include "hullform/geometry/surface_fit.hpp"
#include "hullform/io/surface_file.hpp"
#include "occt_surface.hpp"  // private to hullform_io: the bench compares with OpenCASCADE

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::Footpoint;
using hullform::geometry::FootpointSolver;
using hullform::geometry::ParamDomain;
using hullform::geometry::SurfaceFitOptions;
using hullform::geometry::Vec2;
using hullform::geometry::Vec3;

constexpr double kSigmaMm = 0.5;
constexpr std::uint64_t kSeed = 2007;

struct Settings {
  bool quick = false;
  int runs = 3;
  int seeds = 20;  // noise draws of the accuracy section
  double occt_budget_s = 300;
  std::string sections = "fit,accuracy,develop,map";
  std::string surface_file;

  [[nodiscard]] bool runs_section(const std::string& name) const {
    return ("," + sections + ",").find("," + name + ",") != std::string::npos;
  }
};

// === The table every section prints into

constexpr double kNoCpu = std::numeric_limits<double>::quiet_NaN();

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
  bool measured = true;    // false: only the method, data and note are printed
  double cpu_ms = kNoCpu;  // see the file comment; NaN: not measured
};

class Table {
 public:
  void add(Row row) { rows_.push_back(std::move(row)); }
  Row& last() { return rows_.back(); }

  void print() const {
    std::printf("%-8s %-22s %-9s %9s %-10s %10s %8s %4s %9s %9s %9s %8s  %s\n", "section", "method",
                "data", "points", "layout", "ms", "cpu ms", "it", "res rms", "true max", "true rms",
                "edge", "note");
    for (const Row& r : rows_) {
      if (!r.measured) {
        std::printf("%-8s %-22s %-9s %9zu %-10s %10s %8s %4s %9s %9s %9s %8s  %s\n",
                    r.section.c_str(), r.method.c_str(), r.data.c_str(), r.points, "-", "-", "-",
                    "-", "-", "-", "-", "-", r.note.c_str());
        continue;
      }
      std::printf("%-8s %-22s %-9s %9zu %-10s %10s %8s %4s %9s %9s %9s %8s  %s\n",
                  r.section.c_str(), r.method.c_str(), r.data.c_str(), r.points, r.layout.c_str(),
                  cell(r.ms, 1).c_str(), cell(r.cpu_ms, 1).c_str(), r.iterations.c_str(),
                  cell(r.residual_rms_mm, 4).c_str(), cell(r.true_max_mm, 4).c_str(),
                  cell(r.true_rms_mm, 4).c_str(), cell(r.edge_mm, 3).c_str(), r.note.c_str());
    }
  }

 private:
  // A figure, or "-" where the row has none (NaN).
  static std::string cell(double value, int precision) {
    if (std::isnan(value)) return "-";
    char text[32];
    std::snprintf(text, sizeof text, "%.*f", precision, value);
    return text;
  }

  std::vector<Row> rows_;
};

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();  // a column a row lacks

// === Measures

// Best-of-runs wall time and, separately, best-of-runs process CPU time (all threads), ms.
struct Timing {
  double wall_ms = 1e300;
  double cpu_ms = 1e300;
};

Timing best_timing(int runs, const std::function<void()>& work) {
  Timing best;
  for (int r = 0; r < runs; ++r) {
    const std::clock_t cpu_start = std::clock();
    const auto start = std::chrono::steady_clock::now();
    work();
    const auto wall = std::chrono::steady_clock::now() - start;
    const std::clock_t cpu = std::clock() - cpu_start;
    best.wall_ms = std::min(best.wall_ms, std::chrono::duration<double, std::milli>(wall).count());
    best.cpu_ms = std::min(best.cpu_ms, 1000.0 * static_cast<double>(cpu) / CLOCKS_PER_SEC);
  }
  return best;
}

double best_ms(int runs, const std::function<void()>& work) {
  return best_timing(runs, work).wall_ms;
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
  std::vector<Vec2> true_uv;  // where on the plate each point was sampled (before the noise)
  int rows = 0;               // profiles (organised scans), else 0
  int cols = 0;
};

Scan scan_of(const BSplineSurface& plate, std::size_t count, bool profiles,
             std::uint64_t seed = kSeed,
             const Eigen::Isometry3d& scan_from_design = Eigen::Isometry3d::Identity()) {
  hullform::geometry::SampleOptions o;
  o.count = count;
  o.grid = profiles;
  o.noise_sigma_mm = kSigmaMm;
  o.seed = seed;
  Scan scan;
  const auto samples = hullform::geometry::sample_surface(plate, o, scan_from_design);
  scan.points.reserve(samples.size());
  scan.true_uv.reserve(samples.size());
  for (const auto& s : samples) {
    scan.points.push_back(s.point);
    scan.true_uv.emplace_back(s.u, s.v);
  }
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
  const Timing timing = best_timing(settings.runs, [&] {
    auto fit = hullform::geometry::fit_surface(scan.points, options);
    if (fit) result = std::move(*fit);
  });
  Row row{"fit",  "hullform fit_surface",
          data,   scan.points.size(),
          layout, timing.wall_ms,
          "",     0,
          0,      0,
          0,      ""};
  row.cpu_ms = timing.cpu_ms;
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
  const auto converted = hullform::io::detail::from_occt(*surface);
  if (!converted) {
    row.note = "FAILED: " + converted.error().message;
    row.measured = false;
    table.add(row);
    return std::nullopt;
  }
  const BSplineSurface& fitted = *converted;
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

// === Section: develop

constexpr int kDevelopNodes = 50;  // the 50 x 50 node grid the development target is set on
constexpr double kDevelopTargetMs = 500;

// RA developed into RB at rows x cols nodes: best-of-runs time and the strain of development.
std::optional<hullform::geometry::Development> develop_row(const BSplineSurface& plate, int nodes,
                                                           int runs, const std::string& purpose,
                                                           Table& table) {
  hullform::geometry::DevelopmentOptions o;
  o.rows = o.cols = nodes;
  std::optional<hullform::geometry::Development> developed;
  std::string failure;
  const double ms = best_ms(runs, [&] {
    auto d = hullform::geometry::develop(plate, o);
    if (d) {
      developed = std::move(*d);
    } else {
      failure = d.error().message;
    }
  });
  const std::string layout = std::to_string(nodes) + "x" + std::to_string(nodes) + " nodes";
  Row row{"develop", "hullform develop",
          "design",  static_cast<std::size_t>(nodes * nodes),
          layout,    ms,
          "",        kNone,
          kNone,     kNone,
          kNone,     ""};
  if (!developed) {
    row.note = "FAILED: " + failure;
    row.measured = false;
    table.add(row);
    return std::nullopt;
  }
  char note[256];
  std::snprintf(note, sizeof note, "strain max %.2e mean %.2e, RB fit %.4f mm, %s%s",
                developed->max_strain, developed->mean_strain, developed->developed_fit_max_mm,
                developed->converged ? "converged" : "NOT converged", purpose.c_str());
  row.iterations = std::to_string(developed->iterations);
  row.note = note;
  table.add(row);
  return developed;
}

void develop_section(const Settings& settings, const BSplineSurface& plate, Table& table) {
  const auto developed = develop_row(plate, kDevelopNodes, settings.runs, "", table);
  if (developed) {
    Row& row = table.last();
    row.note +=
        row.ms <= kDevelopTargetMs ? "; target <= 500 ms met" : "; target <= 500 ms NOT met";
  }
  table.add(Row{"develop", "peer: none", "design", kDevelopNodes * kDevelopNodes, "", 0, "", 0, 0,
                0, 0, "OpenCASCADE has no surface development; no other peer at hand", false});
}

// === Section: map

constexpr int kMapNodes = 100;  // 100 x 100 = 10,000 correspondences
constexpr double kMapTargetMs = 10;

// RA in the reference frame with its heights above RB's plane scaled by `share`: a plate
// formed part of the way (the lines a b cross it between a and b, and beyond its outline where
// RB reaches further than RA in plan).
BSplineSurface part_formed(const BSplineSurface& design_reference, double share) {
  std::vector<Vec3> net = design_reference.control_points();
  for (Vec3& p : net) p.z() *= share;
  return BSplineSurface(design_reference.degree_u(), design_reference.degree_v(),
                        design_reference.knots_u(), design_reference.knots_v(),
                        design_reference.count_u(), design_reference.count_v(), std::move(net),
                        design_reference.weights());
}

void map_row(const Settings& settings, const BSplineSurface& measured, const std::string& data,
             const std::vector<Vec3>& a, const std::vector<Vec3>& b, Table& table) {
  std::optional<FootpointSolver> solver;
  const double solver_ms = best_ms(settings.runs, [&] { solver.emplace(measured); });
  std::optional<hullform::geometry::MappingGrid> grid;
  std::string failure;
  const double ms = best_ms(settings.runs, [&] {
    auto g = hullform::geometry::map_correspondences(*solver, kMapNodes, kMapNodes, a, b);
    if (g) {
      grid = std::move(*g);
    } else {
      failure = g.error().message;
    }
  });
  const std::string layout = std::to_string(kMapNodes) + "x" + std::to_string(kMapNodes);
  Row row{"map", "map_correspondences", data, a.size(), layout, ms, "", kNone, kNone, kNone, kNone,
          ""};
  if (!grid) {
    row.note = "FAILED: " + failure;
    row.measured = false;
    table.add(row);
    return;
  }
  int inside = 0, margin = 0, none = 0;
  double max_line_mm = 0;
  for (const auto& n : grid->nodes) {
    inside += n.kind == hullform::geometry::CorrespondenceCase::Inside;
    margin += n.kind == hullform::geometry::CorrespondenceCase::Margin;
    none += n.kind == hullform::geometry::CorrespondenceCase::None;
    if (n.kind != hullform::geometry::CorrespondenceCase::None)
      max_line_mm = std::max(max_line_mm, n.line_distance_mm);
  }
  char note[256];
  std::snprintf(
      note, sizeof note,
      "inside %d margin %d none %d, line max %.1e mm; RD solver %.2f ms; target <= 10 ms %s",
      inside, margin, none, max_line_mm, solver_ms, ms <= kMapTargetMs ? "met" : "NOT met");
  row.note = note;
  table.add(row);
}

void map_section(const Settings& settings, const BSplineSurface& plate, Table& table) {
  // The node pairs: RA's nodes placed above RB (§5.1.1) and their developed points.
  const auto developed = develop_row(plate, kMapNodes, 1, " (the node pairs for map)", table);
  if (!developed) return;
  std::vector<Vec3> a, b;
  for (const auto& node : developed->nodes) {
    a.push_back(node.design_point_reference);
    b.push_back(node.developed_point);
  }
  const BSplineSurface design_reference = plate.transformed(developed->reference_from_design);
  // RD nearly formed: fitted to 1433 scattered points of RA (sigma 0.5 mm), RA as base surface
  // (as hullform map does).
  const Scan scan = scan_of(plate, 1433, false, kSeed, developed->reference_from_design);
  SurfaceFitOptions fit = SurfaceFitOptions::like(plate);
  fit.base_surface = &design_reference;
  const auto fitted = hullform::geometry::fit_surface(scan.points, fit);
  if (fitted) {
    map_row(settings, fitted->surface, "RD fit", a, b, table);
  } else {
    table.add(Row{"map", "map_correspondences", "RD fit", a.size(), "", 0, "", 0, 0, 0, 0,
                  "FAILED: fitting RD: " + fitted.error().message, false});
  }
  map_row(settings, part_formed(design_reference, 0.5), "RD half", a, b, table);
}

// === Section: accuracy of the fit against the true plate, over many noise draws

// The clamped B-spline basis at t: the span s and the degree + 1 values of N_{s-p..s}(t).
int basis_at(const std::vector<double>& knots, int degree, double t, std::vector<double>& n) {
  const int count = static_cast<int>(knots.size()) - degree - 1;
  int span = degree;
  while (span < count - 1 && t >= knots[static_cast<std::size_t>(span + 1)]) ++span;
  const auto k = [&](int i) { return knots[static_cast<std::size_t>(i)]; };
  n.assign(static_cast<std::size_t>(degree + 1), 0.0);
  std::vector<double> left(n.size()), right(n.size());
  n[0] = 1.0;
  for (int j = 1; j <= degree; ++j) {
    const auto uj = static_cast<std::size_t>(j);
    left[uj] = t - k(span + 1 - j);
    right[uj] = k(span + j) - t;
    double saved = 0.0;
    for (std::size_t r = 0; r < uj; ++r) {
      const double temp = n[r] / (right[r + 1] + left[uj - r]);
      n[r] = saved + right[r + 1] * temp;
      saved = left[uj - r] * temp;
    }
    n[uj] = saved;
  }
  return span;
}

// The plain least-squares fit of the points on `layout`'s net with the points' true
// parameters: the best any fit into that net can do on average without a prior, the noise
// floor of the layout. The surface's corners are its corner control points, so their standard
// deviation from the noise alone is sigma sqrt((N^T N)^-1) at those (where the largest errors
// of a dense scan are).
struct NoiseFloor {
  BSplineSurface surface;
  double corner_sd_mm = 0;  // the largest of the four
};

NoiseFloor least_squares_on_true_parameters(const BSplineSurface& layout, const Scan& scan) {
  const int pu = layout.degree_u(), pv = layout.degree_v();
  const int nv = layout.count_v();
  const auto unknowns = static_cast<Eigen::Index>(layout.count_u() * nv);
  Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(unknowns, unknowns);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(unknowns, 3);
  std::vector<double> bu, bv;
  std::vector<Eigen::Index> index;
  std::vector<double> value;
  for (std::size_t k = 0; k < scan.points.size(); ++k) {
    const int su = basis_at(layout.knots_u(), pu, scan.true_uv[k].x(), bu);
    const int sv = basis_at(layout.knots_v(), pv, scan.true_uv[k].y(), bv);
    index.clear();
    value.clear();
    for (int i = 0; i <= pu; ++i)
      for (int j = 0; j <= pv; ++j) {
        index.push_back((su - pu + i) * nv + (sv - pv + j));
        value.push_back(bu[static_cast<std::size_t>(i)] * bv[static_cast<std::size_t>(j)]);
      }
    for (std::size_t r = 0; r < index.size(); ++r) {
      for (std::size_t c = 0; c < index.size(); ++c)
        normal(index[r], index[c]) += value[r] * value[c];
      rhs.row(index[r]) += value[r] * scan.points[k].transpose();
    }
  }
  const auto solver = normal.ldlt();
  const Eigen::MatrixXd net = solver.solve(rhs);
  std::vector<Vec3> points;
  for (Eigen::Index i = 0; i < unknowns; ++i) points.emplace_back(net.row(i).transpose());
  double corner_variance = 0;
  for (const Eigen::Index corner :
       {Eigen::Index{0}, Eigen::Index{nv - 1}, unknowns - nv, unknowns - 1}) {
    corner_variance =
        std::max(corner_variance, solver.solve(Eigen::VectorXd::Unit(unknowns, corner))(corner));
  }
  return {BSplineSurface(pu, pv, layout.knots_u(), layout.knots_v(), layout.count_u(), nv,
                         std::move(points)),
          kSigmaMm * std::sqrt(corner_variance)};
}

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

double worst(const std::vector<double>& values) {
  return *std::max_element(values.begin(), values.end());
}

// Per seed: the true max and RMS of one way of fitting.
struct Draws {
  std::vector<double> ms, residual_rms, max, rms, edge;
  std::vector<double> corner_sd;  // the noise floor's only
  void add(double time_ms, double residual, const Deviation& e) {
    ms.push_back(time_ms);
    residual_rms.push_back(residual);
    max.push_back(e.max_mm);
    rms.push_back(e.rms_mm);
    edge.push_back(e.edge_mm);
  }
};

void draws_row(const std::string& method, std::size_t points, const Draws& d, double max_target,
               double rms_target, Table& table) {
  int met = 0;
  for (std::size_t k = 0; k < d.max.size(); ++k)
    met += d.max[k] <= max_target && (rms_target <= 0 || d.rms[k] <= rms_target);
  char note[256];
  std::snprintf(note, sizeof note, "median of %zu seeds; worst max %.4f rms %.4f; %s %d/%zu",
                d.max.size(), worst(d.max), worst(d.rms),
                rms_target > 0 ? "max <= 0.7 & rms <= 0.1 in" : "max <= 0.02 in", met,
                d.max.size());
  std::string text = note;
  if (!d.corner_sd.empty()) {
    std::snprintf(note, sizeof note, "; corner sd %.4f mm", median(d.corner_sd));
    text += note;
  }
  table.add(Row{"accuracy", method, "scattered", points, "6x6 own", median(d.ms), "",
                median(d.residual_rms), median(d.max), median(d.rms), median(d.edge), text});
}

void accuracy_section(const Settings& settings, const BSplineSurface& plate, Table& table) {
  const SurfaceFitOptions own = SurfaceFitOptions::like(plate);
  std::vector<std::size_t> counts{1433};
  if (!settings.quick) counts.push_back(1'000'000);
  for (const std::size_t count : counts) {
    Draws fitted, floor;
    for (int seed = 1; seed <= settings.seeds; ++seed) {
      const Scan scan = scan_of(plate, count, false, kSeed + static_cast<std::uint64_t>(seed));
      const auto start = std::chrono::steady_clock::now();
      const auto fit = hullform::geometry::fit_surface(scan.points, own);
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
              .count();
      if (!fit) {
        table.add(Row{"accuracy", "hullform fit_surface", "scattered", count, "", 0, "", 0, 0, 0, 0,
                      "FAILED (seed " + std::to_string(seed) + "): " + fit.error().message, false});
        return;
      }
      fitted.add(ms, fit->rms_mm, against_truth(fit->surface, plate));
      const NoiseFloor exact = least_squares_on_true_parameters(plate, scan);
      floor.add(kNone, kNone, against_truth(exact.surface, plate));
      floor.corner_sd.push_back(exact.corner_sd_mm);
    }
    const bool sparse = count < 10'000;
    draws_row("hullform fit_surface", count, fitted, sparse ? 0.7 : 0.02, sparse ? 0.1 : 0, table);
    draws_row("LSQ on true (u,v)", count, floor, sparse ? 0.7 : 0.02, sparse ? 0.1 : 0, table);
  }
}

constexpr const char* kUsage =
    "Usage: mapping [--quick] [--runs N] [--seeds N] [--occt-budget S] [--sections LIST]\n"
    "               [SURFACE.yaml]\n"
    "  --quick         1433 points only\n"
    "  --runs N        timed runs per row, best of them reported (default 3)\n"
    "  --seeds N       noise draws of the accuracy section (default 20)\n"
    "  --occt-budget S OpenCASCADE runs on 10^6 points only if its time on 10^5 points,\n"
    "                  scaled by n^1.5, fits in S seconds (default 300)\n"
    "  --sections LIST comma-separated sections: fit,accuracy,develop,map (default all)\n"
    "  SURFACE.yaml    the plate (default data/samples/plate.yaml)\n";

// The settings, or nothing when the program should stop (help asked for, or bad usage).
std::optional<Settings> parse(int argc, char** argv) {
  Settings s;
  s.surface_file = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--quick") {
      s.quick = true;
    } else if (arg == "--runs" && i + 1 < argc) {
      s.runs = std::max(1, std::stoi(argv[++i]));
    } else if (arg == "--seeds" && i + 1 < argc) {
      s.seeds = std::max(1, std::stoi(argv[++i]));
    } else if (arg == "--occt-budget" && i + 1 < argc) {
      s.occt_budget_s = std::stod(argv[++i]);
    } else if (arg == "--sections" && i + 1 < argc) {
      s.sections = argv[++i];
    } else if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return std::nullopt;
    } else if (arg.rfind("--", 0) == 0) {
      std::fprintf(stderr, "bench/mapping: unknown option %s (or its value missing)\n%s",
                   arg.c_str(), kUsage);
      std::exit(2);
    } else {
      s.surface_file = arg;
    }
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const std::optional<Settings> parsed = parse(argc, argv);
  if (!parsed) return 0;
  const Settings& settings = *parsed;
  auto plate = hullform::io::read_surface(settings.surface_file);
  if (!plate) {
    std::fprintf(stderr, "bench/mapping: %s\n", plate.error().message.c_str());
    return 1;
  }
  std::printf("bench/mapping: %s, scans sigma %.1f mm (seed %llu), best of %d runs\n",
              settings.surface_file.c_str(), kSigmaMm, static_cast<unsigned long long>(kSeed),
              settings.runs);
  Table table;
  if (settings.runs_section("fit")) fit_section(settings, plate->surface, table);
  if (settings.runs_section("accuracy")) accuracy_section(settings, plate->surface, table);
  if (settings.runs_section("develop")) develop_section(settings, plate->surface, table);
  if (settings.runs_section("map")) map_section(settings, plate->surface, table);
  table.print();
  return 0;
}
