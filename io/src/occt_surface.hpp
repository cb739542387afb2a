#pragma once
/// \file
/// Private: conversion between hullform's BSplineSurface and OpenCASCADE's Geom_BSplineSurface.
/// OpenCASCADE stores 1-based pole arrays and distinct knots with multiplicities; hullform
/// stores a row-major net (u-index major) and flat clamped knot vectors. Both conversions are
/// exact: no pole, weight or knot changes value (except the explicit unit scale of from_occt).
/// OpenCASCADE types stay behind hullform_io: only its sources, its white-box tests and the
/// bench programs that compare with OpenCASCADE include this header.

#include <Geom_BSplineSurface.hxx>
#include <Standard_Handle.hxx>
#include <TColStd_Array1OfInteger.hxx>
#include <TColStd_Array1OfReal.hxx>
#include <vector>

#include "hullform/core/result.hpp"
#include "hullform/geometry/bspline_surface.hpp"

namespace hullform::io::detail {

/// The same surface as an OpenCASCADE B-spline (non-periodic, same knots, poles and weights;
/// rational when `surface.is_rational()`). Coordinates are copied as they are (mm).
/// Throws Standard_Failure only if OpenCASCADE rejects a knot vector that hullform accepts
/// (two distinct knots closer than OpenCASCADE's resolution).
[[nodiscard]] opencascade::handle<Geom_BSplineSurface> to_occt(
    const geometry::BSplineSurface& surface);

/// The same surface as a hullform BSplineSurface, every coordinate multiplied by
/// `scale_to_mm` (1.0 when `surface` is already in millimetres; 1000.0 for metres).
/// Periodic directions are made non-periodic first, and a direction whose end knots are not
/// clamped is restricted to its parametric bounds (OpenCASCADE's Segment), which gives clamped
/// knots without changing the shape. Weights are kept only when the surface is rational.
/// Errors: InvalidInput when OpenCASCADE cannot make the surface clamped and non-periodic, or
/// when what it makes is not a valid hullform definition (e.g. a non-finite pole after
/// scaling); the message says which.
[[nodiscard]] Result<geometry::BSplineSurface> from_occt(const Geom_BSplineSurface& surface,
                                                         double scale_to_mm = 1.0);

/// Flat knot vector -> distinct knots and multiplicities (1-based OCCT arrays). Knots are
/// grouped by exact equality: a clamped hullform knot vector repeats its knots bit for bit.
void split_knots(const std::vector<double>& flat, TColStd_Array1OfReal& knots,
                 TColStd_Array1OfInteger& mults);

}  // namespace hullform::io::detail
