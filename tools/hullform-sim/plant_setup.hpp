#pragma once
// The plate of a scenario, as `form`, `serve` and bench/sim_cell set it up: the design prepared by
// the cycle library (RA, its development RB, the node pairs), and the plant that starts as RB on
// the bed where the scenario's crane puts it, with the scenario's hidden truth.

#include "hullform/core/result.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/cycle/step.hpp"
#include "hullform/plant/plant.hpp"
#include "scenario.hpp"

namespace hullform::sim {

/// The scenario's design read and prepared (cycle::prepare_plate). Errors name the file.
[[nodiscard]] Result<cycle::PreparedPlate> prepare_design(const Scenario& s);
/// `design` prepared as the scenario's plate (a surface made in memory, as bench/forming's).
[[nodiscard]] Result<cycle::PreparedPlate> prepare_design(const Scenario& s,
                                                          const geometry::BSplineSurface& design);

/// The plate as delivered: the developed plate RB, flat and stress-free, on the bed.
[[nodiscard]] Result<plant::Plant> make_plant(const Scenario& s,
                                              const cycle::PreparedPlate& design);

/// The controller's side of the scenario: what the cell knows about the plate and its
/// scanner (tolerance, iterations, scanner noise, the fit's net).
[[nodiscard]] cycle::CycleOptions cycle_options(const Scenario& s, int iterations, int threads);

}  // namespace hullform::sim
