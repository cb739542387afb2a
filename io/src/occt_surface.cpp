#include "occt_surface.hpp"

#include <Standard_Failure.hxx>
#include <TColStd_Array2OfReal.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <gp_Pnt.hxx>
#include <string>
#include <vector>

namespace hullform::io::detail {
namespace {

bool is_clamped(const TColStd_Array1OfInteger& mults, int degree) {
  return mults.Value(mults.Lower()) == degree + 1 && mults.Value(mults.Upper()) == degree + 1;
}

std::vector<double> flat_knots(const TColStd_Array1OfReal& sequence) {
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(sequence.Length()));
  for (int i = sequence.Lower(); i <= sequence.Upper(); ++i) out.push_back(sequence.Value(i));
  return out;
}

}  // namespace

// Knots are grouped by exact equality: a clamped hullform knot vector repeats its knots bit
// for bit.
void split_knots(const std::vector<double>& flat, TColStd_Array1OfReal& knots,
                 TColStd_Array1OfInteger& mults) {
  std::vector<double> distinct;
  std::vector<int> counts;
  for (double k : flat) {
    if (!distinct.empty() && k == distinct.back()) {
      ++counts.back();
    } else {
      distinct.push_back(k);
      counts.push_back(1);
    }
  }
  const int n = static_cast<int>(distinct.size());
  knots.Resize(1, n, false);
  mults.Resize(1, n, false);
  for (int i = 0; i < n; ++i) {
    knots.SetValue(i + 1, distinct[static_cast<std::size_t>(i)]);
    mults.SetValue(i + 1, counts[static_cast<std::size_t>(i)]);
  }
}

opencascade::handle<Geom_BSplineSurface> to_occt(const geometry::BSplineSurface& surface) {
  const int n_u = surface.count_u();
  const int n_v = surface.count_v();
  TColgp_Array2OfPnt poles(1, n_u, 1, n_v);
  for (int i = 0; i < n_u; ++i) {
    for (int j = 0; j < n_v; ++j) {
      const geometry::Vec3& p = surface.control_point(i, j);
      poles.SetValue(i + 1, j + 1, gp_Pnt(p.x(), p.y(), p.z()));
    }
  }
  TColStd_Array1OfReal knots_u(1, 1);
  TColStd_Array1OfReal knots_v(1, 1);
  TColStd_Array1OfInteger mults_u(1, 1);
  TColStd_Array1OfInteger mults_v(1, 1);
  split_knots(surface.knots_u(), knots_u, mults_u);
  split_knots(surface.knots_v(), knots_v, mults_v);
  if (!surface.is_rational()) {
    return new Geom_BSplineSurface(poles, knots_u, knots_v, mults_u, mults_v, surface.degree_u(),
                                   surface.degree_v());
  }
  TColStd_Array2OfReal weights(1, n_u, 1, n_v);
  for (int i = 0; i < n_u; ++i) {
    for (int j = 0; j < n_v; ++j) weights.SetValue(i + 1, j + 1, surface.weight(i, j));
  }
  return new Geom_BSplineSurface(poles, weights, knots_u, knots_v, mults_u, mults_v,
                                 surface.degree_u(), surface.degree_v());
}

Result<geometry::BSplineSurface> from_occt(const Geom_BSplineSurface& surface, double scale_to_mm) {
  opencascade::handle<Geom_BSplineSurface> s =
      opencascade::handle<Geom_BSplineSurface>::DownCast(surface.Copy());
  try {
    if (s->IsUPeriodic()) s->SetUNotPeriodic();
    if (s->IsVPeriodic()) s->SetVNotPeriodic();
    if (!is_clamped(s->UMultiplicities(), s->UDegree()) ||
        !is_clamped(s->VMultiplicities(), s->VDegree())) {
      double u1 = 0, u2 = 0, v1 = 0, v2 = 0;
      s->Bounds(u1, u2, v1, v2);
      s->Segment(u1, u2, v1, v2);
    }
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput, std::string("invalid surface: OpenCASCADE cannot "
                                                           "clamp it: ") +
                                                   e.GetMessageString());
  }

  const int n_u = s->NbUPoles();
  const int n_v = s->NbVPoles();
  const bool rational = s->IsURational() || s->IsVRational();
  std::vector<geometry::Vec3> points;
  std::vector<double> weights;
  points.reserve(static_cast<std::size_t>(n_u) * static_cast<std::size_t>(n_v));
  if (rational) weights.reserve(points.capacity());
  for (int i = 1; i <= n_u; ++i) {
    for (int j = 1; j <= n_v; ++j) {
      const gp_Pnt& p = s->Pole(i, j);
      if (scale_to_mm == 1.0) {
        points.emplace_back(p.X(), p.Y(), p.Z());
      } else {
        points.emplace_back(p.X() * scale_to_mm, p.Y() * scale_to_mm, p.Z() * scale_to_mm);
      }
      if (rational) weights.push_back(s->Weight(i, j));
    }
  }
  std::vector<double> knots_u = flat_knots(s->UKnotSequence());
  std::vector<double> knots_v = flat_knots(s->VKnotSequence());
  // OpenCASCADE clamps a domain shorter than its parametric resolution to a single pole, and
  // scaling can overflow a pole: both are the file's data, not a programmer's error.
  if (auto problem = geometry::BSplineSurface::check_definition(
          s->UDegree(), s->VDegree(), knots_u, knots_v, n_u, n_v, points, weights)) {
    return make_error(ErrorCode::InvalidInput, "invalid surface: " + *problem);
  }
  return geometry::BSplineSurface(s->UDegree(), s->VDegree(), std::move(knots_u),
                                  std::move(knots_v), n_u, n_v, std::move(points),
                                  std::move(weights));
}

}  // namespace hullform::io::detail
