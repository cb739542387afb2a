// STEP design surfaces (B_SPLINE_SURFACE and its subtypes) through OpenCASCADE's STEP parser.
// Poles come from StepToGeom with its global length factor pinned to 1 and are scaled once by
// the length unit of the surface's representation context.

#include <Geom_BSplineSurface.hxx>
#include <Geom_BoundedSurface.hxx>
#include <Interface_EntityIterator.hxx>
#include <Interface_Graph.hxx>
#include <STEPControl_Reader.hxx>
#include <StepBasic_ConversionBasedUnit.hxx>
#include <StepBasic_ConversionBasedUnitAndLengthUnit.hxx>
#include <StepBasic_HArray1OfNamedUnit.hxx>
#include <StepBasic_MeasureWithUnit.hxx>
#include <StepBasic_NamedUnit.hxx>
#include <StepBasic_SiUnit.hxx>
#include <StepBasic_Unit.hxx>
#include <StepData_GlobalFactors.hxx>
#include <StepData_StepModel.hxx>
#include <StepGeom_BSplineSurface.hxx>
#include <StepGeom_BSplineSurfaceWithKnotsAndRationalBSplineSurface.hxx>
#include <StepGeom_BezierSurface.hxx>
#include <StepGeom_GeomRepContextAndGlobUnitAssCtxAndGlobUncertaintyAssCtx.hxx>
#include <StepGeom_GeometricRepresentationContextAndGlobalUnitAssignedContext.hxx>
#include <StepGeom_QuasiUniformSurface.hxx>
#include <StepGeom_QuasiUniformSurfaceAndRationalBSplineSurface.hxx>
#include <StepGeom_UniformSurface.hxx>
#include <StepGeom_UniformSurfaceAndRationalBSplineSurface.hxx>
#include <StepRepr_GlobalUnitAssignedContext.hxx>
#include <StepRepr_Representation.hxx>
#include <StepRepr_RepresentationContext.hxx>
#include <StepToGeom.hxx>
#include <TCollection_HAsciiString.hxx>
#include <cctype>
#include <cmath>
#include <deque>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "occt_surface.hpp"
#include "surface_cad.hpp"
#include "surface_formats.hpp"

namespace hullform::io::detail {
namespace {

struct LengthUnit {
  std::string name;
  double mm = 0;
  bool operator<(const LengthUnit& other) const { return mm < other.mm; }
};

std::optional<LengthUnit> si_length(const StepBasic_SiUnit& si) {
  if (si.Name() != StepBasic_sunMetre) return std::nullopt;
  if (!si.HasPrefix()) return LengthUnit{"m", 1000.0};
  switch (si.Prefix()) {
    case StepBasic_spExa:
      return LengthUnit{"Em", 1e21};
    case StepBasic_spPeta:
      return LengthUnit{"Pm", 1e18};
    case StepBasic_spTera:
      return LengthUnit{"Tm", 1e15};
    case StepBasic_spGiga:
      return LengthUnit{"Gm", 1e12};
    case StepBasic_spMega:
      return LengthUnit{"Mm", 1e9};
    case StepBasic_spKilo:
      return LengthUnit{"km", 1e6};
    case StepBasic_spHecto:
      return LengthUnit{"hm", 1e5};
    case StepBasic_spDeca:
      return LengthUnit{"dam", 1e4};
    case StepBasic_spDeci:
      return LengthUnit{"dm", 100.0};
    case StepBasic_spCenti:
      return LengthUnit{"cm", 10.0};
    case StepBasic_spMilli:
      return LengthUnit{"mm", 1.0};
    case StepBasic_spMicro:
      return LengthUnit{"um", 1e-3};
    case StepBasic_spNano:
      return LengthUnit{"nm", 1e-6};
    case StepBasic_spPico:
      return LengthUnit{"pm", 1e-9};
    case StepBasic_spFemto:
      return LengthUnit{"fm", 1e-12};
    case StepBasic_spAtto:
      return LengthUnit{"am", 1e-15};
  }
  return std::nullopt;
}

std::optional<LengthUnit> length_unit(const opencascade::handle<StepBasic_NamedUnit>& unit,
                                      int depth = 0) {
  if (unit.IsNull() || depth > 4) return std::nullopt;
  if (auto si = opencascade::handle<StepBasic_SiUnit>::DownCast(unit); !si.IsNull()) {
    return si_length(*si);
  }
  if (!unit->IsKind(STANDARD_TYPE(StepBasic_ConversionBasedUnitAndLengthUnit))) {
    return std::nullopt;
  }
  auto converted = opencascade::handle<StepBasic_ConversionBasedUnit>::DownCast(unit);
  const opencascade::handle<StepBasic_MeasureWithUnit> factor = converted->ConversionFactor();
  if (factor.IsNull()) return std::nullopt;
  const auto base = length_unit(factor->UnitComponent().NamedUnit(), depth + 1);
  if (!base) return std::nullopt;
  const double mm = factor->ValueComponent() * base->mm;
  if (!std::isfinite(mm) || !(mm > 0)) return std::nullopt;
  std::string name = converted->Name().IsNull() ? "" : upper(converted->Name()->ToCString());
  // Known units get their exact factor (0.0254 m * 1000 is not exactly 25.4).
  const auto snap = [&](const char* short_name, double exact) -> std::optional<LengthUnit> {
    if (std::abs(mm - exact) <= 1e-9 * exact) return LengthUnit{short_name, exact};
    return std::nullopt;
  };
  if (name == "INCH" || name == "IN") {
    if (auto u = snap("in", 25.4)) return u;
  } else if (name == "FOOT" || name == "FT") {
    if (auto u = snap("ft", 304.8)) return u;
  }
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return LengthUnit{name.empty() ? "unnamed unit" : name, mm};
}

std::optional<LengthUnit> context_length_unit(
    const opencascade::handle<StepRepr_RepresentationContext>& context) {
  opencascade::handle<StepRepr_GlobalUnitAssignedContext> units;
  if (auto c = opencascade::handle<
          StepGeom_GeomRepContextAndGlobUnitAssCtxAndGlobUncertaintyAssCtx>::DownCast(context);
      !c.IsNull()) {
    units = c->GlobalUnitAssignedContext();
  } else if (auto c2 = opencascade::handle<
                 StepGeom_GeometricRepresentationContextAndGlobalUnitAssignedContext>::
                 DownCast(context);
             !c2.IsNull()) {
    units = c2->GlobalUnitAssignedContext();
  } else {
    units = opencascade::handle<StepRepr_GlobalUnitAssignedContext>::DownCast(context);
  }
  if (units.IsNull() || units->Units().IsNull()) return std::nullopt;
  for (int i = 1; i <= units->NbUnits(); ++i) {
    if (auto unit = length_unit(units->UnitsValue(i))) return unit;
  }
  return std::nullopt;
}

struct StepFile {
  std::unique_ptr<STEPControl_Reader> reader;  // owns the work session of `model`
  opencascade::handle<StepData_StepModel> model;
  std::vector<opencascade::handle<StepGeom_BSplineSurface>> surfaces;  // file order
  std::unique_ptr<Interface_Graph> graph;
};

Result<StepFile> open_step(const std::filesystem::path& file) {
  if (auto ok = check_readable(file); !ok) return tl::unexpected(ok.error());
  StepFile out;
  out.reader = std::make_unique<STEPControl_Reader>();
  const IFSelect_ReturnStatus status = out.reader->ReadFile(file.c_str());
  if (status == IFSelect_RetDone) out.model = out.reader->StepModel();
  if (out.model.IsNull()) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": expected a STEP file (OpenCASCADE could not read it)");
  }
  for (int i = 1; i <= out.model->NbEntities(); ++i) {
    const opencascade::handle<Standard_Transient>& entity = out.model->Value(i);
    if (entity.IsNull() || !entity->IsKind(STANDARD_TYPE(StepGeom_BSplineSurface))) continue;
    out.surfaces.push_back(opencascade::handle<StepGeom_BSplineSurface>::DownCast(entity));
  }
  return out;
}

// The unit of the representation that (transitively) holds `surface`, found by walking
// "shared by" links upwards; nullopt when no representation with a length unit is reached.
std::optional<LengthUnit> step_unit_of(StepFile& step,
                                       const opencascade::handle<Standard_Transient>& surface) {
  if (!step.graph) step.graph = std::make_unique<Interface_Graph>(step.model);
  std::deque<opencascade::handle<Standard_Transient>> queue{surface};
  std::set<const Standard_Transient*> seen{surface.get()};
  constexpr std::size_t kMaxVisited = 100000;
  while (!queue.empty() && seen.size() < kMaxVisited) {
    const opencascade::handle<Standard_Transient> current = queue.front();
    queue.pop_front();
    if (auto rep = opencascade::handle<StepRepr_Representation>::DownCast(current); !rep.IsNull()) {
      if (auto unit = context_length_unit(rep->ContextOfItems())) return unit;
      continue;
    }
    for (Interface_EntityIterator it = step.graph->Sharings(current); it.More(); it.Next()) {
      if (seen.insert(it.Value().get()).second) queue.push_back(it.Value());
    }
  }
  return std::nullopt;
}

Result<LengthUnit> step_unit(StepFile& step, int index, bool& assumed) {
  assumed = false;
  std::set<LengthUnit> distinct;
  for (int i = 1; i <= step.model->NbEntities(); ++i) {
    auto context =
        opencascade::handle<StepRepr_RepresentationContext>::DownCast(step.model->Value(i));
    if (context.IsNull()) continue;
    if (auto unit = context_length_unit(context)) distinct.insert(*unit);
  }
  if (distinct.size() == 1) return *distinct.begin();
  if (distinct.size() > 1) {
    if (auto unit = step_unit_of(step, step.surfaces[static_cast<std::size_t>(index)])) {
      return *unit;
    }
    return make_error(ErrorCode::Unsupported,
                      "the file has several length units and this surface is in no "
                      "representation that names one");
  }
  assumed = true;
  return LengthUnit{"mm", 1.0};
}

std::string step_type_name(const StepGeom_BSplineSurface& surface) {
  if (surface.IsKind(STANDARD_TYPE(StepGeom_BSplineSurfaceWithKnotsAndRationalBSplineSurface)) ||
      surface.IsKind(STANDARD_TYPE(StepGeom_UniformSurfaceAndRationalBSplineSurface)) ||
      surface.IsKind(STANDARD_TYPE(StepGeom_QuasiUniformSurfaceAndRationalBSplineSurface))) {
    return "rational B_SPLINE_SURFACE";
  }
  if (surface.IsKind(STANDARD_TYPE(StepGeom_BezierSurface))) return "BEZIER_SURFACE";
  if (surface.IsKind(STANDARD_TYPE(StepGeom_UniformSurface))) return "UNIFORM_SURFACE";
  if (surface.IsKind(STANDARD_TYPE(StepGeom_QuasiUniformSurface))) return "QUASI_UNIFORM_SURFACE";
  return "B_SPLINE_SURFACE_WITH_KNOTS";
}

// StepToGeom scales every Cartesian point by a process-wide length factor that a STEP
// transfer sets from the file's units; pin it to 1 so the poles come out as written.
class UnitFactorsPinned {
 public:
  UnitFactorsPinned() {
    StepData_GlobalFactors& f = StepData_GlobalFactors::Intance();
    length_ = f.LengthFactor();
    plane_angle_ = f.PlaneAngleFactor();
    solid_angle_ = f.SolidAngleFactor();
    f.InitializeFactors(1.0, 1.0, 1.0);
  }
  UnitFactorsPinned(const UnitFactorsPinned&) = delete;
  UnitFactorsPinned& operator=(const UnitFactorsPinned&) = delete;
  ~UnitFactorsPinned() {
    StepData_GlobalFactors::Intance().InitializeFactors(length_, plane_angle_, solid_angle_);
  }

 private:
  double length_ = 1, plane_angle_ = 1, solid_angle_ = 1;
};

Result<LoadedSurface> convert_step(StepFile& step, int index, const std::filesystem::path& file) {
  const opencascade::handle<StepGeom_BSplineSurface>& entity =
      step.surfaces[static_cast<std::size_t>(index)];
  const std::string label = "#" + std::to_string(step.model->IdentLabel(entity));
  const std::string type = step_type_name(*entity);
  const std::string where = file.string() + ": STEP " + label + " " + type;
  bool assumed = false;
  auto unit = step_unit(step, index, assumed);
  if (!unit) return make_error(unit.error().code, where + ": " + unit.error().message);

  opencascade::handle<Geom_BSplineSurface> occt;
  {
    UnitFactorsPinned pinned;
    occt =
        opencascade::handle<Geom_BSplineSurface>::DownCast(StepToGeom::MakeBoundedSurface(entity));
  }
  if (occt.IsNull()) {
    return make_error(ErrorCode::InvalidInput,
                      where +
                          ": OpenCASCADE could not build the surface (bad degrees, knots, "
                          "weights or control points)");
  }
  // from_occt refuses what is not a valid surface in mm (a non-finite pole after scaling too).
  auto surface = from_occt(*occt, unit->mm);
  if (!surface) return make_error(surface.error().code, where + ": " + surface.error().message);
  const int available = static_cast<int>(step.surfaces.size());
  LoadedSurface out{std::move(*surface), index, available, "step", unit->name, unit->mm, ""};
  out.description = "surface " + std::to_string(index) + " of " + std::to_string(available) +
                    " (STEP " + label + " " + type + "), " +
                    (assumed ? "file declares no length unit, taken as mm"
                             : conversion_note(unit->name, unit->mm));
  return out;
}

}  // namespace

Result<LoadedSurface> read_step(const std::filesystem::path& file, int surface_index) {
  return read_cad(file, "STEP", surface_index, open_step, convert_step);
}

Result<int> count_step(const std::filesystem::path& file) {
  return count_cad(file, "STEP", open_step);
}

}  // namespace hullform::io::detail
