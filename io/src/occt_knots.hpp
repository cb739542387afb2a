#pragma once
// Private: knot vectors between hullform's flat form and OpenCASCADE's knots + multiplicities.

#include <vector>

#include <TColStd_Array1OfInteger.hxx>
#include <TColStd_Array1OfReal.hxx>

namespace hullform::io::detail {

/// Flat knot vector -> distinct knots and multiplicities (1-based OCCT arrays). Knots are
/// grouped by exact equality: a clamped hullform knot vector repeats its knots bit for bit.
void split_knots(const std::vector<double>& flat, TColStd_Array1OfReal& knots,
                 TColStd_Array1OfInteger& mults);

}  // namespace hullform::io::detail
