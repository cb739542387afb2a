#pragma once
// The plate of a scenario, as `form` and `serve` both set it up: the design prepared by the
// cycle library (RA, its development RB, the node pairs), and the plant that starts as RB on
// the bed where the scenario's crane puts it, with the scenario's hidden truth.

#include "hullform/core/result.hpp"
#include "hullform/cycle/plate.hpp"
#include "hullform/plant/plant.hpp"
#include "scenario.hpp"

namespace hullform::sim {

/// The scenario's design read and prepared (cycle::prepare_plate). Errors name the file.
[[nodiscard]] Result<cycle::PreparedPlate> prepare_design(const Scenario& s);

/// The plate as delivered: the developed plate RB, flat and stress-free, on the bed.
[[nodiscard]] Result<plant::Plant> make_plant(const Scenario& s,
                                              const cycle::PreparedPlate& design);

}  // namespace hullform::sim
