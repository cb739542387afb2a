/// \file
/// bench/footpoints: footpoints of the same query points by hullform and by the peers a user
/// would reach for (SINTEF's SISL s1958, OpenCASCADE's ShapeAnalysis_Surface::ValueOfUV and
/// GeomAPI_ProjectPointOnSurf), with throughput, ratios and the largest disagreement in
/// distance. Every distance, hullform's and the peers', is |p - S(u, v)| evaluated by hullform's
/// BSplineSurface at the (u, v) the method returned, so the comparison is apples to apples.
///
/// Usage: footpoints [--quick] [SURFACE.yaml]
///   SURFACE.yaml  default: the sample design plate data/samples/plate.yaml
///   --quick       only the 10k set (a few seconds)

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

// The peers.
#include <sisl.h>

#include <GeomAPI_ProjectPointOnSurf.hxx>
#include <Geom_BSplineSurface.hxx>
#include <ShapeAnalysis_Surface.hxx>
#include <Standard_Failure.hxx>
#include <gp_Pnt.hxx>
#include <gp_Pnt2d.hxx>

#include "hullform/geometry/bspline_surface.hpp"
#include "hullform/geometry/footpoint.hpp"
#include "hullform/io/surface_file.hpp"
#include "occt_surface.hpp"  // private to hullform_io: the bench compares with OpenCASCADE

namespace {

using hullform::geometry::BSplineSurface;
using hullform::geometry::Footpoint;
using hullform::geometry::FootpointSolver;
using hullform::geometry::Vec2;
using hullform::geometry::Vec3;

// === Settings

constexpr std::uint64_t kSeed = 20240607;
constexpr double kOffsetMm = 100.0;          // signed offset along the normal, up to this
constexpr double kBeyondFraction = 0.30;     // share of points beyond an edge or a corner
constexpr double kBeyondParam = 0.10;        // how far past the domain, as a share of its range
constexpr double kTieMm = 1e-6;              // "farther" means farther by more than this
constexpr double kPeerBudgetS = 30.0;        // a peer slower than this on N points gets a subset
constexpr std::size_t kMinSubset = 100'000;  // ... of at least this many points
constexpr int kShownLosses = 5;              // hullform losses printed per peer

// SISL: aepsco is the computational resolution (unused by most routines), aepsge the geometry
// resolution that stops the Newton iteration of s1773 and the edge searches of s1957.
constexpr double kSislEpsCo = 1e-15;
constexpr double kSislEpsGe = 1e-6;
// OpenCASCADE: ShapeAnalysis_Surface::ValueOfUV's precision (Precision::Confusion()).
constexpr double kOcctPrecision = 1e-7;

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// === Query points

struct QuerySet {
  std::vector<Vec3> points;
  std::vector<Vec2> hint_uv;  // the (clamped) parameter each point was built from
  std::size_t beyond = 0;     // points built past an edge or a corner
};

// Points within 100 mm of the surface: S at a random (u, v), extended linearly along the
// tangents where (u, v) lies past the domain (up to 10 % of its range; 30 % of the points: 2/3
// past one edge, 1/3 past a corner), then offset along the normal by up to +-100 mm. The same
// seed gives the same sequence, so the 10k set is the first 10k points of the 1M set.
QuerySet make_queries(const BSplineSurface& surface, std::size_t count) {
  const auto dom = surface.domain();
  const double ru = dom.u_max - dom.u_min;
  const double rv = dom.v_max - dom.v_min;
  std::mt19937_64 rng(kSeed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  QuerySet q;
  q.points.reserve(count);
  q.hint_uv.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    double u = dom.u_min + ru * unit(rng);
    double v = dom.v_min + rv * unit(rng);
    const double kind = unit(rng);
    const double out_u = kBeyondParam * ru * (1.0 - unit(rng));  // (0, 10 %]
    const double out_v = kBeyondParam * rv * (1.0 - unit(rng));
    const double side_u = unit(rng);
    const double side_v = unit(rng);
    const double offset = kOffsetMm * (2.0 * unit(rng) - 1.0);
    const auto past_u = [&] { u = side_u < 0.5 ? dom.u_min - out_u : dom.u_max + out_u; };
    const auto past_v = [&] { v = side_v < 0.5 ? dom.v_min - out_v : dom.v_max + out_v; };
    if (kind < kBeyondFraction / 3.0) {
      past_u();
    } else if (kind < 2.0 * kBeyondFraction / 3.0) {
      past_v();
    } else if (kind < kBeyondFraction) {
      past_u();
      past_v();
    }
    const double uc = std::clamp(u, dom.u_min, dom.u_max);
    const double vc = std::clamp(v, dom.v_min, dom.v_max);
    if (uc != u || vc != v) ++q.beyond;
    const auto d = surface.derivatives(uc, vc);
    const Vec3 base = d.point + d.du * (u - uc) + d.dv * (v - vc);
    q.points.push_back(base + offset * surface.normal(uc, vc));
    q.hint_uv.emplace_back(uc, vc);
  }
  return q;
}

// === Answers

// One method's answer for one point; distance is hullform's |p - S(u, v)| (NaN: no answer).
struct Answer {
  double u = 0;
  double v = 0;
  double distance_mm = std::numeric_limits<double>::quiet_NaN();
};

struct Run {
  std::string name;
  std::vector<Answer> answers;  // one per point of the set (NaN where not run / failed)
  std::size_t stride = 1;       // every stride-th point was projected
  std::size_t attempted = 0;
  std::size_t failures = 0;  // no answer (counted, not replaced)
  double seconds = 0;
  double own_distance_gap_mm = 0;      // max |method's own distance - hullform's evaluation|
  std::size_t regions[3] = {0, 0, 0};  // hullform only: footpoints interior / edge / corner
  bool is_peer = true;
  [[nodiscard]] double throughput() const { return static_cast<double>(attempted) / seconds; }
};

double eval_distance(const BSplineSurface& s, const Vec3& p, double u, double v) {
  return (p - s.point(u, v)).norm();
}

// Times `fn` (which projects the set once) and keeps the fastest of `repeats` passes.
template <typename Fn>
double best_time(int repeats, Fn&& fn) {
  double best = std::numeric_limits<double>::infinity();
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    best = std::min(best, seconds_since(t0));
  }
  return best;
}

std::vector<Answer> to_answers(const std::vector<Footpoint>& feet, Run& run) {
  std::vector<Answer> out(feet.size());
  for (std::size_t i = 0; i < feet.size(); ++i) {
    out[i] = Answer{feet[i].u, feet[i].v, feet[i].distance_mm};
    ++run.regions[static_cast<std::size_t>(feet[i].region)];
  }
  return out;
}

Run run_hullform_cold(const FootpointSolver& solver, const QuerySet& q, int threads, int repeats) {
  Run run;
  run.name = "hullform cold, " + std::to_string(threads) + (threads == 1 ? " thread" : " threads");
  run.is_peer = false;
  std::vector<Footpoint> feet;
  run.seconds = best_time(repeats, [&] { feet = solver.project_all(q.points, threads); });
  run.answers = to_answers(feet, run);
  run.attempted = q.points.size();
  return run;
}

Run run_hullform_warm(const FootpointSolver& solver, const QuerySet& q, int repeats) {
  Run run;
  run.name = "hullform warm, 1 thread (info)";
  run.is_peer = false;
  std::vector<Footpoint> feet;
  run.seconds = best_time(repeats, [&] { feet = solver.project_all(q.points, q.hint_uv, 1); });
  run.answers = to_answers(feet, run);
  run.attempted = q.points.size();
  return run;
}

// SISL's surface: order = degree + 1, the same clamped knot vectors, coefficients with the
// first parameter direction (u) running fastest.
SISLSurf* to_sisl(const BSplineSurface& s) {
  const int nu = s.count_u();
  const int nv = s.count_v();
  std::vector<double> coef(static_cast<std::size_t>(nu) * static_cast<std::size_t>(nv) * 3);
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const Vec3& c = s.control_point(i, j);
      const std::size_t at = (static_cast<std::size_t>(j) * static_cast<std::size_t>(nu) +
                              static_cast<std::size_t>(i)) *
                             3;
      coef[at] = c.x();
      coef[at + 1] = c.y();
      coef[at + 2] = c.z();
    }
  }
  std::vector<double> ku = s.knots_u();
  std::vector<double> kv = s.knots_v();
  // icopy = 1: SISL copies the arrays.
  return newSurf(nu, nv, s.degree_u() + 1, s.degree_v() + 1, ku.data(), kv.data(), coef.data(), 1,
                 3, 1);
}

// Largest |SISL's S(u, v) - hullform's S(u, v)| over a grid: proves the conversion.
double sisl_conversion_error(SISLSurf* sisl, const BSplineSurface& s) {
  const auto dom = s.domain();
  double worst = 0;
  for (int a = 0; a <= 20; ++a) {
    for (int b = 0; b <= 20; ++b) {
      double par[2] = {dom.u_min + (dom.u_max - dom.u_min) * a / 20.0,
                       dom.v_min + (dom.v_max - dom.v_min) * b / 20.0};
      int left1 = 0, left2 = 0, stat = 0;
      double xyz[3];
      s1424(sisl, 0, 0, par, &left1, &left2, xyz, &stat);
      worst = std::max(worst, (Vec3(xyz[0], xyz[1], xyz[2]) - s.point(par[0], par[1])).norm());
    }
  }
  return worst;
}

// Every `stride`-th point projected by `project(p, answer, own_distance) -> bool`.
template <typename Project>
Run run_peer(std::string name, const BSplineSurface& s, const QuerySet& q, std::size_t stride,
             int repeats, Project&& project) {
  Run run;
  run.name = std::move(name);
  run.stride = stride;
  run.answers.assign(q.points.size(), Answer{});
  std::vector<double> own(q.points.size(), std::numeric_limits<double>::quiet_NaN());
  std::vector<char> ok(q.points.size(), 0);
  run.seconds = best_time(repeats, [&] {
    for (std::size_t i = 0; i < q.points.size(); i += stride) {
      ok[i] = project(q.points[i], run.answers[i], own[i]) ? 1 : 0;
    }
  });
  for (std::size_t i = 0; i < q.points.size(); i += stride) {
    ++run.attempted;
    Answer& a = run.answers[i];
    if (!ok[i]) {
      ++run.failures;
      a.distance_mm = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    a.distance_mm = eval_distance(s, q.points[i], a.u, a.v);
    run.own_distance_gap_mm = std::max(run.own_distance_gap_mm, std::abs(own[i] - a.distance_mm));
  }
  return run;
}

struct Peers {
  SISLSurf* sisl = nullptr;
  std::optional<ShapeAnalysis_Surface> shape_analysis;
  GeomAPI_ProjectPointOnSurf projector;
  hullform::geometry::ParamDomain domain;
};

Run run_sisl(Peers& peers, const BSplineSurface& s, const QuerySet& q, std::size_t stride,
             int repeats) {
  return run_peer("SISL s1958", s, q, stride, repeats, [&](const Vec3& p, Answer& a, double& own) {
    double point[3] = {p.x(), p.y(), p.z()};
    double par[2] = {0, 0};
    int stat = 0;
    s1958(peers.sisl, point, 3, kSislEpsCo, kSislEpsGe, par, &own, &stat);
    a.u = par[0];
    a.v = par[1];
    return stat >= 0;
  });
}

Run run_shape_analysis(Peers& peers, const BSplineSurface& s, const QuerySet& q, std::size_t stride,
                       int repeats) {
  return run_peer("OCCT ShapeAnalysis_Surface::ValueOfUV", s, q, stride, repeats,
                  [&](const Vec3& p, Answer& a, double& own) {
                    try {
                      const gp_Pnt2d uv = peers.shape_analysis->ValueOfUV(
                          gp_Pnt(p.x(), p.y(), p.z()), kOcctPrecision);
                      a.u = uv.X();
                      a.v = uv.Y();
                      own = peers.shape_analysis->Gap();
                      return std::isfinite(a.u) && std::isfinite(a.v);
                    } catch (const Standard_Failure&) {
                      return false;
                    }
                  });
}

Run run_geomapi(Peers& peers, const BSplineSurface& s, const QuerySet& q, std::size_t stride,
                int repeats) {
  return run_peer("OCCT GeomAPI_ProjectPointOnSurf", s, q, stride, repeats,
                  [&](const Vec3& p, Answer& a, double& own) {
                    try {
                      peers.projector.Perform(gp_Pnt(p.x(), p.y(), p.z()));
                      if (!peers.projector.IsDone() || peers.projector.NbPoints() == 0) {
                        return false;
                      }
                      peers.projector.LowerDistanceParameters(a.u, a.v);
                      own = peers.projector.LowerDistance();
                      return true;
                    } catch (const Standard_Failure&) {
                      return false;
                    }
                  });
}

// === Report

struct Disagreement {
  double hf_farther_mm = -std::numeric_limits<double>::infinity();     // max(hf - other)
  double other_farther_mm = -std::numeric_limits<double>::infinity();  // max(other - hf)
  std::size_t other_worse = 0;                                         // other > hf + tie
  std::size_t hf_worse = 0;                                            // hf > other + tie
  std::size_t compared = 0;
  std::vector<std::size_t> losses;  // first few points where hf > other + tie
};

Disagreement compare(const Run& hf, const Run& other) {
  Disagreement d;
  for (std::size_t i = 0; i < hf.answers.size(); ++i) {
    const double o = other.answers[i].distance_mm;
    if (std::isnan(o)) continue;
    const double h = hf.answers[i].distance_mm;
    ++d.compared;
    d.hf_farther_mm = std::max(d.hf_farther_mm, h - o);
    d.other_farther_mm = std::max(d.other_farther_mm, o - h);
    if (o > h + kTieMm) ++d.other_worse;
    if (h > o + kTieMm) {
      ++d.hf_worse;
      if (d.losses.size() < static_cast<std::size_t>(kShownLosses)) d.losses.push_back(i);
    }
  }
  return d;
}

std::string with_commas(double value) {
  const auto n = static_cast<long long>(std::llround(value));
  std::string digits = std::to_string(n < 0 ? -n : n);
  std::string out;
  for (std::size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return n < 0 ? "-" + out : out;
}

struct SetSummary {
  double worst_vs_best_peer_mm = -std::numeric_limits<double>::infinity();
  std::size_t hf_farther_than_best = 0;
  double hf1_throughput = 0;
  double hf_all_throughput = 0;
  double sisl_throughput = 0;
};

SetSummary report(const std::string& title, const QuerySet& q, const std::vector<Run>& runs) {
  const Run& hf1 = runs.front();
  double sisl_tp = 0;
  for (const Run& r : runs) {
    if (r.name.rfind("SISL", 0) == 0) sisl_tp = r.throughput();
  }
  std::printf("\n== %s: %s points, %s beyond an edge or a corner (%.1f %%)\n", title.c_str(),
              with_commas(static_cast<double>(q.points.size())).c_str(),
              with_commas(static_cast<double>(q.beyond)).c_str(),
              100.0 * static_cast<double>(q.beyond) / static_cast<double>(q.points.size()));
  std::printf("%-40s %9s %8s %12s %8s %8s %15s %15s %10s %8s\n", "method", "points", "seconds",
              "points/s", "vs hf-1t", "vs SISL", "max(hf-it) mm", "max(it-hf) mm", "it worse",
              "failed");
  for (const Run& r : runs) {
    const double tp = r.throughput();
    std::printf("%-40s %9s %8.3f %12s %7.2fx %7.2fx", r.name.c_str(),
                with_commas(static_cast<double>(r.attempted)).c_str(), r.seconds,
                with_commas(tp).c_str(), tp / hf1.throughput(), sisl_tp > 0 ? tp / sisl_tp : 0.0);
    if (&r == &hf1) {
      std::printf(" %15s %15s %10s %8s\n", "-", "-", "-", "-");
      continue;
    }
    const Disagreement d = compare(hf1, r);
    std::printf(" %+15.3e %+15.3e %10s %8s\n", d.hf_farther_mm, d.other_farther_mm,
                with_commas(static_cast<double>(d.other_worse)).c_str(),
                with_commas(static_cast<double>(r.failures)).c_str());
  }
  std::printf(
      "columns: max(hf-it) = max over points of hullform's distance minus this method's "
      "(positive = hullform farther; target <= +1e-6 mm); max(it-hf) = how much farther "
      "this method can be; 'it worse' = points where it is > 1e-6 mm farther than "
      "hullform; failed = no answer (GeomAPI: NbPoints() == 0; excluded from the "
      "distance columns). Ratios are throughput ratios.\n");
  std::printf("hullform's footpoints: %s interior, %s on an edge, %s at a corner\n",
              with_commas(static_cast<double>(hf1.regions[0])).c_str(),
              with_commas(static_cast<double>(hf1.regions[1])).c_str(),
              with_commas(static_cast<double>(hf1.regions[2])).c_str());
  for (const Run& r : runs) {
    if (r.stride > 1) {
      std::printf(
          "note: %s ran on every k-th point, k = %zu (%s points; all would take > ~%.0f s); its "
          "comparison and the verdict use those points only.\n",
          r.name.c_str(), r.stride, with_commas(static_cast<double>(r.attempted)).c_str(),
          kPeerBudgetS);
    }
  }
  for (const Run& r : runs) {
    if (r.is_peer) {
      std::printf(
          "check: %s: its own distance vs hullform's |p - S(u,v)| at its (u,v): "
          "max |diff| = %.3e mm\n",
          r.name.c_str(), r.own_distance_gap_mm);
    }
  }

  // Points where hullform is farther than a peer: shown for debugging.
  for (const Run& r : runs) {
    if (!r.is_peer) continue;
    const Disagreement d = compare(hf1, r);
    if (d.hf_worse == 0) continue;
    std::printf("LOSS: hullform farther than %s by > 1e-6 mm on %zu point(s); first %zu:\n",
                r.name.c_str(), d.hf_worse, d.losses.size());
    for (std::size_t i : d.losses) {
      const Vec3& p = q.points[i];
      const Answer& h = hf1.answers[i];
      const Answer& o = r.answers[i];
      std::printf("  #%zu p = (%.17g, %.17g, %.17g) built from (u,v) = (%.17g, %.17g)\n", i, p.x(),
                  p.y(), p.z(), q.hint_uv[i].x(), q.hint_uv[i].y());
      std::printf("      hullform (u,v) = (%.17g, %.17g) d = %.12f mm\n", h.u, h.v, h.distance_mm);
      std::printf("      peer     (u,v) = (%.17g, %.17g) d = %.12f mm  (diff %+.3e mm)\n", o.u, o.v,
                  o.distance_mm, h.distance_mm - o.distance_mm);
    }
  }

  SetSummary sum;
  sum.hf1_throughput = hf1.throughput();
  sum.sisl_throughput = sisl_tp;
  sum.hf_all_throughput = runs[1].throughput();  // cold on all cores (bench_set's order)
  for (std::size_t i = 0; i < q.points.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (const Run& r : runs) {
      if (r.is_peer && !std::isnan(r.answers[i].distance_mm)) {
        best = std::min(best, r.answers[i].distance_mm);
      }
    }
    if (!std::isfinite(best)) continue;
    const double diff = hf1.answers[i].distance_mm - best;
    sum.worst_vs_best_peer_mm = std::max(sum.worst_vs_best_peer_mm, diff);
    if (diff > kTieMm) ++sum.hf_farther_than_best;
  }
  return sum;
}

SetSummary bench_set(const std::string& title, std::size_t count, const BSplineSurface& surface,
                     const FootpointSolver& solver, Peers& peers,
                     const std::vector<double>& small_rates, std::vector<double>* rates_out) {
  const auto t0 = std::chrono::steady_clock::now();
  const QuerySet q = make_queries(surface, count);
  std::printf("\n[%s] query points built in %.2f s\n", title.c_str(), seconds_since(t0));
  std::fflush(stdout);
  // hullform: best of 3 passes (it is fast; fewer timer and load spikes). Peers: best of 3 on
  // small sets, one pass on large ones.
  const int peer_repeats = count <= 100'000 ? 3 : 1;
  const int all = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  std::vector<Run> runs;
  runs.push_back(run_hullform_cold(solver, q, 1, 3));
  runs.push_back(run_hullform_cold(solver, q, all, 3));
  runs.push_back(run_hullform_warm(solver, q, 3));

  // A peer whose rate on the small set predicts more than the budget runs on every k-th point,
  // k fixed so the subset has kMinSubset points (the same subset whatever the machine's speed).
  const auto stride_for = [&](std::size_t peer) -> std::size_t {
    if (peer >= small_rates.size() || small_rates[peer] <= 0) return 1;
    const double predicted = static_cast<double>(count) / small_rates[peer];
    return predicted <= kPeerBudgetS ? 1 : std::max<std::size_t>(1, count / kMinSubset);
  };
  runs.push_back(run_sisl(peers, surface, q, stride_for(0), peer_repeats));
  std::fflush(stdout);
  runs.push_back(run_shape_analysis(peers, surface, q, stride_for(1), peer_repeats));
  std::fflush(stdout);
  runs.push_back(run_geomapi(peers, surface, q, stride_for(2), peer_repeats));
  if (rates_out != nullptr) {
    rates_out->clear();
    for (std::size_t i = 3; i < runs.size(); ++i) rates_out->push_back(runs[i].throughput());
  }
  return report(title, q, runs);
}

}  // namespace

int main(int argc, char** argv) {
  const auto t_start = std::chrono::steady_clock::now();
  std::string path = std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml";
  bool quick = false;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--quick") {
      quick = true;
    } else if (!arg.empty() && arg[0] == '-') {
      std::fprintf(stderr, "usage: footpoints [--quick] [SURFACE.yaml]\n");
      return 2;
    } else {
      path = arg;
    }
  }
  auto loaded = hullform::io::read_surface(path, 0);
  if (!loaded) {
    std::fprintf(stderr, "footpoints: %s\n", loaded.error().message.c_str());
    return 1;
  }
  const BSplineSurface& surface = loaded->surface;
  const auto box = surface.control_box();
  std::printf("bench/footpoints: %s\n", path.c_str());
  std::printf(
      "surface: degree %d x %d, net %d x %d, control box %.1f x %.1f x %.1f mm; "
      "%u hardware threads; seed %llu\n",
      surface.degree_u(), surface.degree_v(), surface.count_u(), surface.count_v(), box.size().x(),
      box.size().y(), box.size().z(), std::thread::hardware_concurrency(),
      static_cast<unsigned long long>(kSeed));
  std::printf(
      "distances: every method's distance is |p - S(u,v)| evaluated by hullform's "
      "BSplineSurface at the (u,v) that method returned.\n");
  std::printf(
      "peers run on one thread; SISL s1958(aepsco %.0e, aepsge %.0e mm) makes its own "
      "start guess; ValueOfUV(precision %.0e mm); GeomAPI_ProjectPointOnSurf Init once on "
      "the domain (default tolerance, Extrema_ExtAlgo_Grad), Perform per point.\n",
      kSislEpsCo, kSislEpsGe, kOcctPrecision);
  std::printf("hullform warm: hint = the in-domain parameter the point was built from.\n");

  // Set-up, not timed per point.
  auto t0 = std::chrono::steady_clock::now();
  const FootpointSolver solver(surface);
  const double t_solver = seconds_since(t0);
  Peers peers;
  peers.domain = surface.domain();
  t0 = std::chrono::steady_clock::now();
  peers.sisl = to_sisl(surface);
  const double t_sisl = seconds_since(t0);
  const double sisl_error = sisl_conversion_error(peers.sisl, surface);
  t0 = std::chrono::steady_clock::now();
  const opencascade::handle<Geom_BSplineSurface> occt = hullform::io::detail::to_occt(surface);
  peers.shape_analysis.emplace(occt);
  const double t_sas = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  peers.projector.Init(occt, peers.domain.u_min, peers.domain.u_max, peers.domain.v_min,
                       peers.domain.v_max);
  const double t_proj = seconds_since(t0);
  std::printf(
      "set-up (not in the timings): hullform solver %.2f ms, SISL newSurf %.2f ms "
      "(max |S_sisl - S_hullform| = %.1e mm), to_occt + ShapeAnalysis_Surface %.2f ms, "
      "GeomAPI_ProjectPointOnSurf::Init %.2f ms\n",
      1e3 * t_solver, 1e3 * t_sisl, sisl_error, 1e3 * t_sas, 1e3 * t_proj);
  if (sisl_error > 1e-9) {
    std::fprintf(stderr, "footpoints: SISL surface does not match hullform's (%.3e mm)\n",
                 sisl_error);
    return 1;
  }

  std::vector<double> rates;
  const SetSummary small = bench_set("N = 10,000", 10'000, surface, solver, peers, {}, &rates);
  std::fflush(stdout);
  const SetSummary large =
      quick ? small : bench_set("N = 1,000,000", 1'000'000, surface, solver, peers, rates, nullptr);

  // The 10k set is the prefix of the 1M set: the distance verdict takes the worse of the two
  // runs (same points), the throughputs come from the largest set run.
  const double worst = std::max(small.worst_vs_best_peer_mm, large.worst_vs_best_peer_mm);
  const std::size_t lost = std::max(small.hf_farther_than_best, large.hf_farther_than_best);
  std::printf("\n== verdict (%s set)\n", quick ? "10k" : "1M");
  const std::string lost_text =
      lost == 0 ? "" : ", on " + with_commas(static_cast<double>(lost)) + " points";
  std::printf("hullform never farther than best peer (+1e-6 mm): %s (worst %+.3e mm%s)\n",
              lost == 0 ? "yes" : "no", worst, lost_text.c_str());
  std::printf("1-thread throughput vs SISL: %.1fx (target >= 10x)\n",
              large.hf1_throughput / large.sisl_throughput);
  std::printf("cold footpoints/s on all cores: %s (target 2,000,000)\n",
              with_commas(large.hf_all_throughput).c_str());
  std::printf("total run time %.1f s\n", seconds_since(t_start));
  freeSurf(peers.sisl);
  return 0;
}
