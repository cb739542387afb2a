// Development of RA into the flat plate RB: exact answers on developable shapes (plane,
// cylinder, cone), Gauss's Theorema Egregium on spherical caps, invariance, grid convergence,
// the §5.1.1 placement, and the sample plate.

#include "hullform/geometry/development.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "hullform/geometry/registration.hpp"
#include "shapes.hpp"

namespace hullform::geometry {
namespace {

using test::kPi;

Development develop_ok(const BSplineSurface& s, int rows, int cols) {
  DevelopmentOptions o;
  o.rows = rows;
  o.cols = cols;
  auto d = develop(s, o);
  if (!d) throw std::runtime_error("develop failed: " + d.error().message);
  return std::move(*d);
}

std::vector<Vec3> developed_points(const Development& d) {
  std::vector<Vec3> out;
  for (const DevelopmentNode& n : d.nodes) out.push_back(n.developed_point);
  return out;
}

// Largest distance between `to` and the best rigid image of `from` (Horn).
double rigid_misfit_mm(const std::vector<Vec3>& from, const std::vector<Vec3>& to) {
  const Eigen::Isometry3d t = horn_rigid_transform(from, to);
  double worst = 0;
  for (std::size_t k = 0; k < from.size(); ++k)
    worst = std::max(worst, (t * from[k] - to[k]).norm());
  return worst;
}

// Length of the polyline through the developed nodes (i0 + k di, j0 + k dj).
double developed_polyline_mm(const Development& d, int i0, int j0, int di, int dj, int count) {
  double length = 0;
  for (int k = 0; k + 1 < count; ++k)
    length += (d.at(i0 + (k + 1) * di, j0 + (k + 1) * dj).developed_point -
               d.at(i0 + k * di, j0 + k * dj).developed_point)
                  .norm();
  return length;
}

// Area centroid of the developed node mesh, both diagonal splits of every quad.
Vec3 developed_mesh_centroid(const Development& d) {
  Vec3 moment = Vec3::Zero();
  double area = 0;
  auto add = [&](const Vec3& a, const Vec3& b, const Vec3& c) {
    const double w = 0.5 * (b - a).cross(c - a).norm();
    moment += w * (a + b + c) / 3.0;
    area += w;
  };
  for (int i = 0; i + 1 < d.rows; ++i)
    for (int j = 0; j + 1 < d.cols; ++j) {
      const Vec3 &p00 = d.at(i, j).developed_point, &p10 = d.at(i + 1, j).developed_point;
      const Vec3 &p01 = d.at(i, j + 1).developed_point, &p11 = d.at(i + 1, j + 1).developed_point;
      add(p00, p10, p01);
      add(p10, p11, p00);
      add(p11, p01, p10);
      add(p01, p00, p11);
    }
  return moment / area;
}

// === Test shapes beyond shapes.hpp

/// Frustum of a cone about the z axis: the quarter circle of radius r0 at z = 0 (v = 0) ruled
/// to the one of radius r1 at z = h (v = 1); u runs along the rational quarter arc.
BSplineSurface make_frustum(double r0, double r1, double h) {
  std::vector<Vec3> pts;
  std::vector<double> wts;
  const double w[3] = {1.0, test::kS, 1.0};
  const Vec2 arc[3] = {Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) {
      const double r = j == 0 ? r0 : r1;
      pts.emplace_back(r * arc[i].x(), r * arc[i].y(), j == 0 ? 0.0 : h);
      wts.push_back(w[i]);
    }
  return BSplineSurface(2, 1, {0, 0, 0, 1, 1, 1}, {0, 0, 1, 1}, 3, 2, pts, wts);
}

/// The cone's exact development: the annular sector of radii s0..s1 (distances to the apex
/// along a generator), angle theta * sin(half-angle).
Vec3 frustum_developed(double r0, double r1, double h, double u, double v) {
  const double slant = std::hypot(r0 - r1, h);
  const double s0 = r0 * slant / (r0 - r1), s1 = r1 * slant / (r0 - r1);
  const double s = s0 + (s1 - s0) * v;
  const double phi = test::quarter_angle(u) * (r0 - r1) / slant;
  return Vec3(s * std::cos(phi), s * std::sin(phi), 0);
}

/// Spherical cap of radius R around (R, 0, 0): latitude and longitude both in [-delta, delta]
/// (u, v), an exact biquadratic NURBS of revolution. Area 4 R^2 delta sin(delta).
BSplineSurface make_sphere_cap(double R, double delta) {
  const double c = std::cos(delta), s = std::sin(delta);
  const Vec2 profile[3] = {Vec2(R * c, -R * s), Vec2(R / c, 0), Vec2(R * c, R * s)};  // (r, z)
  const Vec2 circle[3] = {Vec2(c, -s), Vec2(1 / c, 0), Vec2(c, s)};
  const double w[3] = {1.0, c, 1.0};
  std::vector<Vec3> pts;
  std::vector<double> wts;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      pts.emplace_back(profile[i].x() * circle[j].x(), profile[i].x() * circle[j].y(),
                       profile[i].y());
      wts.push_back(w[i] * w[j]);
    }
  return BSplineSurface(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3, pts, wts);
}

/// The azimuthal-equidistant map of the cap (about its centre) is a feasible development: it
/// keeps geodesic distance s from the centre and stretches the circle there by
/// lambda = (s/R) / sin(s/R). Its energy  int |E|^2 dA = int (lambda^2 - 1)^2 / 4 dA, by
/// Gauss-Legendre quadrature over latitude and longitude.
double azimuthal_equidistant_energy_mm2(double R, double delta) {
  static const double x[10] = {-0.9739065285171717, -0.8650633666889845, -0.6794095682990244,
                               -0.4333953941292472, -0.1488743389816312, 0.1488743389816312,
                               0.4333953941292472,  0.6794095682990244,  0.8650633666889845,
                               0.9739065285171717};
  static const double w[10] = {0.0666713443086881, 0.1494513491505806, 0.2190863625159820,
                               0.2692667193099963, 0.2955242247147529, 0.2955242247147529,
                               0.2692667193099963, 0.2190863625159820, 0.1494513491505806,
                               0.0666713443086881};
  double sum = 0;
  for (int a = 0; a < 4; ++a)  // four sub-intervals per direction
    for (int b = 0; b < 4; ++b)
      for (int i = 0; i < 10; ++i)
        for (int j = 0; j < 10; ++j) {
          const double lat = -delta + delta / 2 * (a + 0.5 * (1 + x[i]));
          const double lon = -delta + delta / 2 * (b + 0.5 * (1 + x[j]));
          const double angle = std::acos(std::cos(lat) * std::cos(lon));
          const double lambda = angle < 1e-8 ? 1.0 : angle / std::sin(angle);
          const double e = 0.5 * (lambda * lambda - 1);
          sum += w[i] * w[j] * (delta / 4) * (delta / 4) * R * R * std::cos(lat) * e * e;
        }
  return sum;
}

/// A plane with a curvilinear parameterisation: a bicubic net on the plane through o spanned
/// by a, b, its Greville grid bent in-plane, so the parameter lines and the boundary curve
/// inside the plane.
BSplineSurface make_curvilinear_plane() {
  const std::vector<double> k{0, 0, 0, 0, 0.5, 1, 1, 1, 1};
  const auto g = test::greville(3, k);
  const Vec3 o(100, -50, 20), a = Vec3(600, 0, 150), b = Vec3(-60, 400, 80);
  std::vector<Vec3> pts;
  for (std::size_t i = 0; i < g.size(); ++i)
    for (std::size_t j = 0; j < g.size(); ++j) {
      const double s = g[i] + 0.12 * std::sin(kPi * g[j]) * (1 - g[i]) + 0.05 * g[j] * g[j];
      const double t = g[j] + 0.10 * std::sin(2 * kPi * g[i]) * g[j] - 0.04 * g[i] * g[j];
      pts.push_back(o + s * a + t * b);
    }
  return BSplineSurface(3, 3, k, k, static_cast<int>(g.size()), static_cast<int>(g.size()), pts);
}

/// Reads the native YAML of data/samples/plate.yaml (polynomial, `degree`, `knots_u`,
/// `knots_v`, rows of `control_points`): the geometry tests do not link io/.
BSplineSurface read_sample_plate() {
  std::ifstream in(std::string(HULLFORM_DATA_DIR) + "/samples/plate.yaml");
  if (!in) throw std::runtime_error("cannot open the sample plate");
  auto numbers = [](std::string text) {
    for (char& c : text)
      if (c == '[' || c == ']' || c == ',') c = ' ';
    std::istringstream s(text);
    std::vector<double> v;
    for (double x; s >> x;) v.push_back(x);
    return v;
  };
  std::vector<double> degree, ku, kv;
  std::vector<Vec3> pts;
  int rows = 0, cols = 0;
  for (std::string line; std::getline(in, line);) {
    line = line.substr(0, line.find('#'));
    auto value = [&](const char* key) { return line.substr(std::string(key).size()); };
    if (line.rfind("degree:", 0) == 0) degree = numbers(value("degree:"));
    if (line.rfind("knots_u:", 0) == 0) ku = numbers(value("knots_u:"));
    if (line.rfind("knots_v:", 0) == 0) kv = numbers(value("knots_v:"));
    if (line.rfind("weights:", 0) == 0)
      throw std::runtime_error("sample plate reader: weights unsupported");
    if (line.find("- [[") != std::string::npos) {
      const std::vector<double> row = numbers(line.substr(line.find("- [[") + 1));
      cols = static_cast<int>(row.size() / 3);
      ++rows;
      for (std::size_t k = 0; k + 2 < row.size(); k += 3)
        pts.emplace_back(row[k], row[k + 1], row[k + 2]);
    }
  }
  if (degree.size() != 2) throw std::runtime_error("sample plate reader: no degree");
  return BSplineSurface(static_cast<int>(degree[0]), static_cast<int>(degree[1]), ku, kv, rows,
                        cols, pts);
}

// === Exact answers on developable surfaces

TEST(Development, CylinderDevelopsIsometrically) {
  const double R = 500, L = 800;
  const BSplineSurface cylinder = test::make_cylinder(R, L).surface;
  const Development d = develop_ok(cylinder, 30, 30);
  EXPECT_TRUE(d.converged);
  EXPECT_LT(d.max_strain, 1e-6);
  const double exact_area = R * test::kHalfPi * L;
  EXPECT_NEAR(d.area_design_mm2, exact_area, 1e-9 * exact_area);
  EXPECT_NEAR(d.area_developed_mm2, exact_area, 1e-6 * exact_area);
  // Boundary lengths: the quarter circles (u, at v = 0 and 1) and the generators (v).
  EXPECT_NEAR(developed_polyline_mm(d, 0, 0, 1, 0, d.rows), R * test::kHalfPi, 1e-6 * R);
  EXPECT_NEAR(developed_polyline_mm(d, 0, d.cols - 1, 1, 0, d.rows), R * test::kHalfPi, 1e-6 * R);
  EXPECT_NEAR(developed_polyline_mm(d, 0, 0, 0, 1, d.cols), L, 1e-6 * L);
  EXPECT_NEAR(developed_polyline_mm(d, d.rows - 1, 0, 0, 1, d.cols), L, 1e-6 * L);
  // Every node where the exact development (R theta(u), L v) puts it.
  std::vector<Vec3> exact;
  for (const DevelopmentNode& n : d.nodes)
    exact.emplace_back(R * test::quarter_angle(n.u), L * n.v, 0);
  EXPECT_LT(rigid_misfit_mm(exact, developed_points(d)), 1e-6);
  // RB between the nodes too, within the fit's tolerance.
  const Eigen::Isometry3d rb_from_exact = horn_rigid_transform(exact, developed_points(d));
  test::Rng rng(11);
  SCOPED_TRACE(rng.trace());
  double worst = 0;
  for (int k = 0; k < 200; ++k) {
    const double u = rng.uniform(0, 1), v = rng.uniform(0, 1);
    worst = std::max(worst, (d.developed_surface.point(u, v) -
                             rb_from_exact * Vec3(R * test::quarter_angle(u), L * v, 0))
                                .norm());
  }
  EXPECT_LT(worst, DevelopmentOptions{}.fit_tolerance_mm);
  EXPECT_LE(d.developed_fit_max_mm, DevelopmentOptions{}.fit_tolerance_mm);
}

// A 30 mm plate whose concave face is the quarter cylinder: its middle is the cylinder of
// radius R + h/2 in the face's parameterisation, and develops isometrically to that width.
TEST(Development, MidSurfaceOfACylindricalFaceIsTheCylinderHalfAThicknessOut) {
  const double R = 500, L = 800, h = 30;
  const BSplineSurface face = test::make_cylinder(R, L).surface;
  const Vec3 up = face.normal(0.5, 0.5);  // toward the axis: the face looks at it
  SurfaceFitOptions layout;
  layout.ctrl_u = 12;
  layout.ctrl_v = 4;
  layout.parameterization = Parameterization::BaseSurface;
  auto mid = mid_surface(face, up, h, layout);
  ASSERT_TRUE(mid) << mid.error().message;
  test::Rng rng(5);
  SCOPED_TRACE(rng.trace());
  for (int k = 0; k < 200; ++k) {
    const double u = rng.uniform(0, 1), v = rng.uniform(0, 1);
    const Vec3 p = mid->point(u, v);
    EXPECT_NEAR(std::hypot(p.x(), p.z()), R + 0.5 * h, 5e-3) << u << " " << v;
    EXPECT_LT((p - (face.point(u, v) - 0.5 * h * face.normal(u, v))).norm(), 5e-3) << u << " " << v;
  }
  const Development d = develop_ok(*mid, 30, 30);
  const double exact_area = (R + 0.5 * h) * test::kHalfPi * L;
  EXPECT_NEAR(d.area_developed_mm2, exact_area, 1e-5 * exact_area);
  EXPECT_LT(d.max_strain, 1e-5);
  EXPECT_FALSE(mid_surface(face, up, 0.0, layout));
  EXPECT_FALSE(mid_surface(face, Vec3::Zero(), h, layout));
}

// Its parameter circles are not geodesics, so this exercises the geodesic edge lengths.
TEST(Development, ConeDevelopsIntoItsAnnularSector) {
  const double r0 = 600, r1 = 250, h = 500;
  const Development d = develop_ok(make_frustum(r0, r1, h), 25, 12);
  EXPECT_LT(d.max_strain, 1e-6);
  std::vector<Vec3> exact;
  for (const DevelopmentNode& n : d.nodes) exact.push_back(frustum_developed(r0, r1, h, n.u, n.v));
  EXPECT_LT(rigid_misfit_mm(exact, developed_points(d)), 1e-4);
  const double slant = std::hypot(r0 - r1, h);
  const double exact_area = 0.5 * test::kHalfPi * (r0 + r1) * slant;
  EXPECT_NEAR(d.area_developed_mm2, exact_area, 1e-6 * exact_area);
}

TEST(Development, PlaneDevelopsToItself) {
  // Straight parameter lines make every geodesic a straight parameter segment; the bent ones
  // leave the geodesic edge lengths an O(h^4) error (largest at the most sheared corner).
  struct Case {
    std::string name;
    BSplineSurface plane;
    double strain;
  };
  const std::vector<Case> planes{
      {"plane-bilinear", test::shape("plane-bilinear").surface, 1e-12},
      {"plane-cubic-tilted", test::shape("plane-cubic-tilted").surface, 1e-12},
      {"curvilinear-plane", make_curvilinear_plane(), 1e-6}};
  for (const auto& [name, plane, strain] : planes) {
    SCOPED_TRACE(name);
    const Development d = develop_ok(plane, 20, 24);
    EXPECT_LT(d.max_strain, strain);
    EXPECT_NEAR(d.area_developed_mm2, d.area_design_mm2, 1e-9 * d.area_design_mm2);
    std::vector<Vec3> design;
    for (const DevelopmentNode& n : d.nodes) design.push_back(n.design_point);
    EXPECT_LT(rigid_misfit_mm(design, developed_points(d)), 1e-4);
    // Placed, RA lies in RB's plane on top of RB.
    double worst = 0;
    for (const DevelopmentNode& n : d.nodes)
      worst = std::max(worst, (n.design_point_reference - n.developed_point).norm());
    EXPECT_LT(worst, 1e-4);
  }
}

// === Doubly curved: Gauss forbids an isometry; the strain scales as (size / R)^2

TEST(Development, SphericalCapStrainFollowsTheTheoremaEgregium) {
  const double R = 1000;
  std::vector<double> max_strain, energy;
  for (double delta : {0.05, 0.1, 0.2}) {
    SCOPED_TRACE("half-angle " + std::to_string(delta));
    const BSplineSurface cap = make_sphere_cap(R, delta);
    const Development d = develop_ok(cap, 30, 30);
    EXPECT_TRUE(d.converged);
    EXPECT_NEAR(d.area_design_mm2, 4 * R * R * delta * std::sin(delta), 1e-9 * R * R);
    // Upper bound: the azimuthal-equidistant map is feasible, so the optimum's energy is lower.
    const double feasible = azimuthal_equidistant_energy_mm2(R, delta);
    EXPECT_LT(d.energy_mm2, feasible);
    // Lower bound: with every stretch within 1 +- e, the geodesic disc of radius R delta inside
    // the cap maps to a plane region of area >= (1-e)^2 A and perimeter <= (1+e) P; the plane's
    // isoperimetric inequality P^2 >= 4 pi A then needs e >= tan^2(delta / 4).
    EXPECT_GT(d.max_strain, std::pow(std::tan(delta / 4), 2));
    const double corner = std::acos(std::cos(delta) * std::cos(delta));
    EXPECT_LT(d.max_strain, corner / std::sin(corner) - 1);  // below the feasible map's largest
    max_strain.push_back(d.max_strain);
    energy.push_back(d.energy_mm2);
  }
  for (std::size_t k = 0; k + 1 < max_strain.size(); ++k) {  // each size doubles
    EXPECT_NEAR(max_strain[k + 1] / max_strain[k], 4.0, 0.1);
    EXPECT_NEAR(energy[k + 1] / energy[k], 64.0, 3.0);  // area x strain^2: 2^2 x 4^2
  }
}

// === Properties

TEST(Development, StrainsDoNotDependOnWhereTheDesignLies) {
  const BSplineSurface plate = test::shape("rational-plate").surface;
  const Development base = develop_ok(plate, 20, 20);
  test::Rng rng(4);
  SCOPED_TRACE(rng.trace());
  for (int trial = 0; trial < 2; ++trial) {
    const Eigen::Isometry3d moved_from_design = test::random_rigid(rng);
    const Development moved = develop_ok(plate.transformed(moved_from_design), 20, 20);
    EXPECT_NEAR(moved.max_strain, base.max_strain, 1e-10);
    EXPECT_NEAR(moved.mean_strain, base.mean_strain, 1e-10);
    EXPECT_NEAR(moved.area_developed_mm2, base.area_developed_mm2, 1e-9 * base.area_developed_mm2);
    for (std::size_t k = 0; k < base.nodes.size(); ++k) {
      const DevelopmentNode &a = base.nodes[k], &b = moved.nodes[k];
      ASSERT_NEAR(b.strain_major, a.strain_major, 1e-10) << "node " << k;
      ASSERT_NEAR(b.strain_minor, a.strain_minor, 1e-10) << "node " << k;
      // The reference frame belongs to RB, so RB and the placed RA do not move at all.
      ASSERT_LT((b.developed_point - a.developed_point).norm(), 1e-6) << "node " << k;
      ASSERT_LT((b.design_point_reference - a.design_point_reference).norm(), 1e-6) << "node " << k;
      if (a.strain_major - a.strain_minor > 1e-6) {  // the direction is defined
        ASSERT_GT(std::abs(b.major_direction.dot(moved_from_design.linear() * a.major_direction)),
                  1 - 1e-6);
      }
    }
    EXPECT_TRUE((moved.reference_from_design * moved_from_design)
                    .isApprox(base.reference_from_design, 1e-8));
  }
}

TEST(Development, RefiningTheNodeGridConverges) {
  const BSplineSurface plate = test::shape("plate").surface;
  // Nested grids: node (i, j) of the coarsest is (2i, 2j) of the next and (4i, 4j) of the last.
  const Development d17 = develop_ok(plate, 17, 17), d33 = develop_ok(plate, 33, 33),
                    d65 = develop_ok(plate, 65, 65);
  double strain_a = 0, strain_b = 0, point_a = 0, point_b = 0;
  for (int i = 0; i < 17; ++i)
    for (int j = 0; j < 17; ++j) {
      const DevelopmentNode &c = d17.at(i, j), &m = d33.at(2 * i, 2 * j), &f = d65.at(4 * i, 4 * j);
      ASSERT_NEAR(c.u, f.u, 1e-15);
      strain_a = std::max(strain_a, std::abs(c.strain_major - m.strain_major) +
                                        std::abs(c.strain_minor - m.strain_minor));
      strain_b = std::max(strain_b, std::abs(m.strain_major - f.strain_major) +
                                        std::abs(m.strain_minor - f.strain_minor));
      point_a = std::max(point_a, (c.developed_point - m.developed_point).norm());
      point_b = std::max(point_b, (m.developed_point - f.developed_point).norm());
    }
  std::cout << "strain change 17->33 " << strain_a << ", 33->65 " << strain_b
            << "; developed point change " << point_a << " mm, " << point_b << " mm; energy "
            << d17.energy_mm2 << ", " << d33.energy_mm2 << ", " << d65.energy_mm2 << " mm^2\n";
  EXPECT_LT(strain_b, 0.6 * strain_a);
  EXPECT_LT(point_b, 0.6 * point_a);
  EXPECT_LT(strain_b, 0.1 * d65.max_strain);
  EXPECT_LT(std::abs(d33.energy_mm2 - d65.energy_mm2),
            0.6 * std::abs(d17.energy_mm2 - d33.energy_mm2));
}

// === Placement (§5.1.1)

TEST(Development, PlacesTheDesignAboveTheDevelopedPlate) {
  for (const std::string name : {"plate", "saddle", "quarter-cylinder", "rational-plate"}) {
    SCOPED_TRACE(name);
    const BSplineSurface design = test::shape(name).surface;
    const Development d = develop_ok(design, 24, 20);
    const double size = test::shape(name).size_mm;
    // RB in z = 0, its mass centre at the origin.
    for (const DevelopmentNode& n : d.nodes) ASSERT_EQ(n.developed_point.z(), 0.0);
    EXPECT_LT(developed_mesh_centroid(d).norm(), 1e-9 * size);
    // RA above RB, touching it at its lowest point (dense sampling of the placed surface).
    const BSplineSurface placed = design.transformed(d.reference_from_design);
    double lowest = std::numeric_limits<double>::infinity();
    const int n = 300;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j) {
        const ParamDomain dom = placed.domain();
        const double u = dom.u_min + (dom.u_max - dom.u_min) * i / n,
                     v = dom.v_min + (dom.v_max - dom.v_min) * j / n;
        lowest = std::min(lowest, placed.point(u, v).z());
      }
    EXPECT_GE(lowest, -1e-9 * size);
    EXPECT_LT(lowest, 1e-3);
    // Mass centres matched in plan: RA's area centroid by quadrature, independent of the mesh.
    Vec3 moment = Vec3::Zero();
    double area = 0;
    const int q = 200;
    for (int i = 0; i < q; ++i)
      for (int j = 0; j < q; ++j) {
        const ParamDomain dom = placed.domain();
        const double u = dom.u_min + (dom.u_max - dom.u_min) * (i + 0.5) / q;
        const double v = dom.v_min + (dom.v_max - dom.v_min) * (j + 0.5) / q;
        const SurfaceDerivatives e = placed.derivatives(u, v);
        const double w = e.du.cross(e.dv).norm();
        moment += w * e.point;
        area += w;
      }
    const Vec3 centroid = moment / area;
    EXPECT_LT(std::hypot(centroid.x(), centroid.y()), 5e-5 * size);  // the node mesh's O(h^2)
    EXPECT_LT((d.reference_from_design * d.design_mass_centre).head<2>().norm(), 1e-9 * size);
    // The design's normal comes out up, and a_i sits over b_i: no small turn of RA about the
    // vertical or a tilt brings the nodes nearer to their developed points.
    const ParamDomain dom = design.domain();
    const Vec3 up = d.reference_from_design.linear() *
                    design.normal(0.5 * (dom.u_min + dom.u_max), 0.5 * (dom.v_min + dom.v_max));
    EXPECT_GT(up.z(), 0.5);
    auto spread = [&](const Eigen::Matrix3d& turn) {
      double sum = 0;
      for (const DevelopmentNode& node : d.nodes) {
        const Vec3 a = node.design_point_reference;
        const Vec3 turned = turn * Vec3(a.x(), a.y(), 0) + Vec3(0, 0, a.z());
        sum += (turned - node.developed_point).head<2>().squaredNorm();
      }
      return sum;
    };
    const double placed_spread = spread(Eigen::Matrix3d::Identity());
    for (double angle : {-0.01, 0.01})
      EXPECT_GT(spread(Eigen::AngleAxisd(angle, Vec3::UnitZ()).toRotationMatrix()), placed_spread);
    // The mapping step reads a and b in the one frame.
    for (const DevelopmentNode& node : d.nodes)
      ASSERT_LT((node.design_point_reference - d.reference_from_design * node.design_point).norm(),
                1e-9);
  }
}

TEST(Development, DevelopedSurfaceIsThePlanarFitOfTheNodes) {
  const BSplineSurface plate = test::shape("plate").surface;
  const Development d = develop_ok(plate, 30, 30);
  const BSplineSurface& rb = d.developed_surface;
  EXPECT_EQ(rb.degree_u(), plate.degree_u());
  EXPECT_EQ(rb.degree_v(), plate.degree_v());
  EXPECT_FALSE(rb.is_rational());
  EXPECT_EQ(rb.knots_u().front(), plate.knots_u().front());
  EXPECT_EQ(rb.knots_u().back(), plate.knots_u().back());
  for (const Vec3& p : rb.control_points()) ASSERT_EQ(p.z(), 0.0);
  double worst = 0;
  for (const DevelopmentNode& n : d.nodes)
    worst = std::max(worst, (rb.point(n.u, n.v) - n.developed_point).norm());
  EXPECT_NEAR(worst, d.developed_fit_max_mm, 1e-9);
  EXPECT_LE(worst, DevelopmentOptions{}.fit_tolerance_mm);
  EXPECT_NEAR(rb.area_mm2(), d.area_developed_mm2, 1e-5 * d.area_developed_mm2);
}

// === The sample plate

TEST(Development, SamplePlateDevelopsWithSmallStrain) {
  const BSplineSurface plate = read_sample_plate();
  for (int nodes : {30, 50}) {
    SCOPED_TRACE(std::to_string(nodes) + " nodes");
    const Development d = develop_ok(plate, nodes, nodes);
    std::cout << "sample plate " << nodes << "x" << nodes << ": max strain " << d.max_strain
              << ", mean " << d.mean_strain << ", area design " << d.area_design_mm2
              << " mm^2, developed " << d.area_developed_mm2 << " mm^2, " << d.iterations
              << " Newton iterations, fit " << d.developed_fit_max_mm << " mm\n";
    EXPECT_TRUE(d.converged);
    EXPECT_GT(d.max_strain, 0);
    EXPECT_LT(d.max_strain, 2e-3);
    EXPECT_LT(d.mean_strain, 5e-4);
    EXPECT_NEAR(d.area_developed_mm2, d.area_design_mm2, 1e-4 * d.area_design_mm2);
    for (const DevelopmentNode& n : d.nodes) {
      ASSERT_GE(n.strain_major, n.strain_minor);
      ASSERT_NEAR(n.major_direction.norm(), 1, 1e-12);
      ASSERT_NEAR(n.major_direction_developed.norm(), 1, 1e-12);
      ASSERT_NEAR(n.major_direction.dot(plate.normal(n.u, n.v)), 0, 1e-12);
    }
  }
}

// === Errors

TEST(Development, RejectsNonsense) {
  const BSplineSurface plate = test::shape("plate").surface;
  for (auto [rows, cols] :
       {std::pair{1, 5}, std::pair{5, 1}, std::pair{0, 0}, std::pair{2000, 3}}) {
    DevelopmentOptions o;
    o.rows = rows;
    o.cols = cols;
    const auto d = develop(plate, o);
    ASSERT_FALSE(d.has_value());
    EXPECT_EQ(d.error().code, ErrorCode::InvalidInput);
    EXPECT_NE(d.error().message.find("node grid"), std::string::npos) << d.error().message;
  }
  DevelopmentOptions bad;
  bad.step_tolerance_mm = 0;
  EXPECT_EQ(develop(plate, bad).error().code, ErrorCode::InvalidInput);
  // A surface collapsed onto a line has no area.
  std::vector<Vec3> line;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) line.emplace_back(100.0 * i + 50.0 * j, 0, 0);
  const BSplineSurface collapsed(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3, line);
  const auto d = develop(collapsed);
  ASSERT_FALSE(d.has_value());
  EXPECT_EQ(d.error().code, ErrorCode::InvalidInput);
  EXPECT_NE(d.error().message.find("degenerate"), std::string::npos) << d.error().message;
}

TEST(Development, TwoByTwoNodesIsEnough) {
  const Development d = develop_ok(test::shape("plane-bilinear").surface, 2, 2);
  EXPECT_LT(d.max_strain, 1e-9);
  EXPECT_NEAR(d.area_developed_mm2, 300.0 * 200.0, 1e-6);
}

}  // namespace
}  // namespace hullform::geometry
