// IGES and STEP design surfaces through OpenCASCADE.
//
// Units are handled here, not by OpenCASCADE: nothing is "transferred" (no TransferRoots, so
// xstep.cascade.unit and the reader's unit conversion never run). IGES poles come straight
// from the type-128 entity's parameter data; STEP poles come from StepToGeom with its global
// length factor pinned to 1. The file's declared unit is then applied once, here, as an exact
// factor to millimetres.

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include <Geom_BSplineSurface.hxx>
#include <Geom_BoundedSurface.hxx>
#include <IGESControl_Reader.hxx>
#include <IGESData_GlobalSection.hxx>
#include <IGESData_IGESModel.hxx>
#include <IGESGeom_BSplineSurface.hxx>
#include <Interface_EntityIterator.hxx>
#include <Interface_Graph.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <STEPControl_Reader.hxx>
#include <Standard_Failure.hxx>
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
#include <TColStd_Array1OfInteger.hxx>
#include <TColStd_Array1OfReal.hxx>
#include <TColStd_Array2OfReal.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <TCollection_HAsciiString.hxx>

#include "hullform/io/occt_surface.hpp"
#include "surface_formats.hpp"

namespace hullform::io::detail {
namespace {

// === OpenCASCADE session: one at a time, and silent

std::mutex& occt_mutex() {
  static std::mutex mutex;
  return mutex;
}

// Holds the OpenCASCADE lock and removes the default messenger's printers (which write to
// stdout) while a file is read; restores them afterwards.
class OcctSession {
 public:
  OcctSession() : lock_(occt_mutex()) {
    Message_SequenceOfPrinters& printers = Message::DefaultMessenger()->ChangePrinters();
    saved_ = printers;
    printers.Clear();
  }
  OcctSession(const OcctSession&) = delete;
  OcctSession& operator=(const OcctSession&) = delete;
  ~OcctSession() { Message::DefaultMessenger()->ChangePrinters() = saved_; }

 private:
  std::lock_guard<std::mutex> lock_;
  Message_SequenceOfPrinters saved_;
};

// NotFound / IoError before OpenCASCADE sees the path (its own messages are vague).
Result<void> check_readable(const std::filesystem::path& file) {
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    return make_error(ErrorCode::NotFound, file.string() + ": cannot open: no such file");
  }
  if (std::filesystem::is_directory(status)) {
    return make_error(ErrorCode::IoError, file.string() + ": is a directory, not a file");
  }
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    return make_error(ErrorCode::IoError, file.string() + ": cannot open: " +
                                              std::generic_category().message(err));
  }
  ::close(fd);
  return {};
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string conversion_note(const std::string& unit, double scale_to_mm) {
  if (scale_to_mm == 1.0) return "file unit " + unit;
  return "file unit " + unit + ", converted to mm";
}

bool is_clamped(const std::vector<double>& knots, int degree) {
  const auto p = static_cast<std::size_t>(degree);
  if (knots.size() < 2 * (p + 1)) return false;
  for (std::size_t i = 1; i <= p; ++i) {
    if (knots[i] != knots[0] || knots[knots.size() - 1 - i] != knots.back()) return false;
  }
  return true;
}

// Flat knots -> distinct knots + multiplicities, grouping exactly equal values.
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
  knots.Resize(1, static_cast<int>(distinct.size()), false);
  mults.Resize(1, static_cast<int>(distinct.size()), false);
  for (std::size_t i = 0; i < distinct.size(); ++i) {
    knots.SetValue(static_cast<int>(i) + 1, distinct[i]);
    mults.SetValue(static_cast<int>(i) + 1, counts[i]);
  }
}

// A surface from raw data (already in mm). Clamped data is used as it is; unclamped knot
// vectors go through OpenCASCADE, which restricts the surface to its parametric bounds.
Result<geometry::BSplineSurface> build_surface(int p, int q, std::vector<double> knots_u,
                                               std::vector<double> knots_v, int n_u, int n_v,
                                               std::vector<geometry::Vec3> points,
                                               std::vector<double> weights,
                                               const std::string& where) {
  if (is_clamped(knots_u, p) && is_clamped(knots_v, q)) {
    if (auto problem = geometry::BSplineSurface::check_definition(p, q, knots_u, knots_v, n_u, n_v,
                                                                  points, weights)) {
      return make_error(ErrorCode::InvalidInput, where + ": invalid surface: " + *problem);
    }
    return geometry::BSplineSurface(p, q, std::move(knots_u), std::move(knots_v), n_u, n_v,
                                    std::move(points), std::move(weights));
  }
  if (p < 1 || q < 1 || p > geometry::kMaxDegree || q > geometry::kMaxDegree || n_u <= p ||
      n_v <= q || knots_u.size() != static_cast<std::size_t>(n_u + p + 1) ||
      knots_v.size() != static_cast<std::size_t>(n_v + q + 1)) {
    return make_error(ErrorCode::InvalidInput,
                      where + ": invalid surface: degrees, knot counts and net size disagree");
  }
  try {
    TColgp_Array2OfPnt poles(1, n_u, 1, n_v);
    TColStd_Array2OfReal w(1, n_u, 1, n_v);
    for (int i = 0; i < n_u; ++i) {
      for (int j = 0; j < n_v; ++j) {
        const std::size_t k = static_cast<std::size_t>(i) * static_cast<std::size_t>(n_v) +
                              static_cast<std::size_t>(j);
        poles.SetValue(i + 1, j + 1, gp_Pnt(points[k].x(), points[k].y(), points[k].z()));
        w.SetValue(i + 1, j + 1, weights.empty() ? 1.0 : weights[k]);
      }
    }
    TColStd_Array1OfReal ku(1, 1), kv(1, 1);
    TColStd_Array1OfInteger mu(1, 1), mv(1, 1);
    split_knots(knots_u, ku, mu);
    split_knots(knots_v, kv, mv);
    opencascade::handle<Geom_BSplineSurface> occt =
        weights.empty() ? new Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q)
                        : new Geom_BSplineSurface(poles, w, ku, kv, mu, mv, p, q);
    return from_occt(*occt, 1.0);
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput,
                      where + ": invalid surface: " + e.GetMessageString());
  } catch (const std::exception& e) {
    return make_error(ErrorCode::InvalidInput, where + ": invalid surface: " + e.what());
  }
}

// === IGES

struct IgesUnit {
  std::string name;
  double mm = 0;
};

std::optional<IgesUnit> iges_unit_from_flag(int flag) {
  switch (flag) {
    case 1: return IgesUnit{"in", 25.4};
    case 2: return IgesUnit{"mm", 1.0};
    case 4: return IgesUnit{"ft", 304.8};
    case 5: return IgesUnit{"mi", 1609344.0};
    case 6: return IgesUnit{"m", 1000.0};
    case 7: return IgesUnit{"km", 1000000.0};
    case 8: return IgesUnit{"mil", 0.0254};
    case 9: return IgesUnit{"um", 0.001};
    case 10: return IgesUnit{"cm", 10.0};
    case 11: return IgesUnit{"uin", 0.0000254};
    default: return std::nullopt;
  }
}

std::optional<IgesUnit> iges_unit_from_name(const std::string& raw) {
  const std::string name = upper(raw);
  if (name == "IN" || name == "INCH") return iges_unit_from_flag(1);
  if (name == "MM") return iges_unit_from_flag(2);
  if (name == "FT") return iges_unit_from_flag(4);
  if (name == "MI") return iges_unit_from_flag(5);
  if (name == "M") return iges_unit_from_flag(6);
  if (name == "KM") return iges_unit_from_flag(7);
  if (name == "MIL") return iges_unit_from_flag(8);
  if (name == "UM" || name == "MICRON") return iges_unit_from_flag(9);
  if (name == "CM") return iges_unit_from_flag(10);
  if (name == "UIN") return iges_unit_from_flag(11);
  return std::nullopt;
}

struct IgesFile {
  // The reader owns the work session; destroying it clears the model's global section.
  std::unique_ptr<IGESControl_Reader> reader;
  opencascade::handle<IGESData_IGESModel> model;
  std::vector<opencascade::handle<IGESGeom_BSplineSurface>> surfaces;  // directory order
};

Result<IgesFile> open_iges(const std::filesystem::path& file) {
  if (auto ok = check_readable(file); !ok) return tl::unexpected(ok.error());
  IgesFile out;
  out.reader = std::make_unique<IGESControl_Reader>();
  const IFSelect_ReturnStatus status = out.reader->ReadFile(file.c_str());
  if (status == IFSelect_RetDone) out.model = out.reader->IGESModel();
  if (out.model.IsNull()) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": expected an IGES file (OpenCASCADE could not read it)");
  }
  for (int i = 1; i <= out.model->NbEntities(); ++i) {
    const opencascade::handle<IGESData_IGESEntity> entity = out.model->Entity(i);
    if (entity.IsNull() || entity->TypeNumber() != 128) continue;
    auto surface = opencascade::handle<IGESGeom_BSplineSurface>::DownCast(entity);
    if (!surface.IsNull()) out.surfaces.push_back(surface);
  }
  return out;
}

Result<IgesUnit> iges_unit(const IGESData_IGESModel& model, const std::filesystem::path& file) {
  const IGESData_GlobalSection& global = model.GlobalSection();
  const int flag = global.UnitFlag();
  const opencascade::handle<TCollection_HAsciiString> name = global.UnitName();
  const std::string unit_name = name.IsNull() ? std::string() : std::string(name->ToCString());
  if (flag == 3 || !iges_unit_from_flag(flag)) {
    if (auto unit = iges_unit_from_name(unit_name)) return *unit;
    return make_error(ErrorCode::Unsupported,
                      file.string() + ": IGES global section: unit flag " +
                          std::to_string(flag) + " with unit name '" + unit_name +
                          "' is not a length unit hullform knows");
  }
  return *iges_unit_from_flag(flag);
}

Result<LoadedSurface> convert_iges(const IgesFile& iges, int index,
                                   const std::filesystem::path& file) {
  auto unit = iges_unit(*iges.model, file);
  if (!unit) return tl::unexpected(unit.error());
  const opencascade::handle<IGESGeom_BSplineSurface>& e =
      iges.surfaces[static_cast<std::size_t>(index)];
  const int de = iges.model->DNum(e);
  const std::string where = file.string() + ": IGES entity 128 (DE " + std::to_string(de) + ")";

  const int p = e->DegreeU();
  const int q = e->DegreeV();
  const int n_u = e->NbPolesU();
  const int n_v = e->NbPolesV();
  if (p < 1 || q < 1 || n_u < 2 || n_v < 2 || e->NbKnotsU() != n_u + p + 1 ||
      e->NbKnotsV() != n_v + q + 1) {
    return make_error(ErrorCode::InvalidInput,
                      where + ": inconsistent degrees, knot counts and net size");
  }
  std::vector<double> knots_u;
  std::vector<double> knots_v;
  for (int i = -p; i <= e->UpperIndexU() + 1; ++i) knots_u.push_back(e->KnotU(i));
  for (int i = -q; i <= e->UpperIndexV() + 1; ++i) knots_v.push_back(e->KnotV(i));
  // Note: the parameter range U(0), U(1), V(0), V(1) at the end of the entity is not used;
  // the surface is taken over its knot vectors' natural domain (as OpenCASCADE does too).

  const bool transformed = e->HasTransf();
  std::vector<geometry::Vec3> points;
  std::vector<double> weights;
  points.reserve(static_cast<std::size_t>(n_u) * static_cast<std::size_t>(n_v));
  weights.reserve(points.capacity());
  bool all_equal = true;
  for (int i = 0; i < n_u; ++i) {
    for (int j = 0; j < n_v; ++j) {
      const gp_Pnt pole = transformed ? e->TransformedPole(i, j) : e->Pole(i, j);
      points.emplace_back(pole.X() * unit->mm, pole.Y() * unit->mm, pole.Z() * unit->mm);
      weights.push_back(e->Weight(i, j));
      if (weights.back() != weights.front()) all_equal = false;
    }
  }
  for (const geometry::Vec3& point : points) {
    if (!point.allFinite()) return make_error(ErrorCode::InvalidInput, where + ": non-finite pole");
  }
  if (all_equal) weights.clear();  // constant weights: the same polynomial surface

  auto surface = build_surface(p, q, std::move(knots_u), std::move(knots_v), n_u, n_v,
                               std::move(points), std::move(weights), where);
  if (!surface) return tl::unexpected(surface.error());
  const int available = static_cast<int>(iges.surfaces.size());
  LoadedSurface out{std::move(*surface), index, available, "iges", unit->name, unit->mm, ""};
  out.description = "surface " + std::to_string(index) + " of " + std::to_string(available) +
                    " (IGES entity 128, DE " + std::to_string(de) + "), " +
                    conversion_note(unit->name, unit->mm);
  return out;
}

// === STEP

struct LengthUnit {
  std::string name;
  double mm = 0;
  bool operator<(const LengthUnit& other) const { return mm < other.mm; }
};

std::optional<LengthUnit> si_length(const StepBasic_SiUnit& si) {
  if (si.Name() != StepBasic_sunMetre) return std::nullopt;
  if (!si.HasPrefix()) return LengthUnit{"m", 1000.0};
  switch (si.Prefix()) {
    case StepBasic_spExa: return LengthUnit{"Em", 1e21};
    case StepBasic_spPeta: return LengthUnit{"Pm", 1e18};
    case StepBasic_spTera: return LengthUnit{"Tm", 1e15};
    case StepBasic_spGiga: return LengthUnit{"Gm", 1e12};
    case StepBasic_spMega: return LengthUnit{"Mm", 1e9};
    case StepBasic_spKilo: return LengthUnit{"km", 1e6};
    case StepBasic_spHecto: return LengthUnit{"hm", 1e5};
    case StepBasic_spDeca: return LengthUnit{"dam", 1e4};
    case StepBasic_spDeci: return LengthUnit{"dm", 100.0};
    case StepBasic_spCenti: return LengthUnit{"cm", 10.0};
    case StepBasic_spMilli: return LengthUnit{"mm", 1.0};
    case StepBasic_spMicro: return LengthUnit{"um", 1e-3};
    case StepBasic_spNano: return LengthUnit{"nm", 1e-6};
    case StepBasic_spPico: return LengthUnit{"pm", 1e-9};
    case StepBasic_spFemto: return LengthUnit{"fm", 1e-12};
    case StepBasic_spAtto: return LengthUnit{"am", 1e-15};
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
  if (auto c = opencascade::handle<StepGeom_GeomRepContextAndGlobUnitAssCtxAndGlobUncertaintyAssCtx>::
          DownCast(context);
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
    if (auto rep = opencascade::handle<StepRepr_Representation>::DownCast(current);
        !rep.IsNull()) {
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
    auto context = opencascade::handle<StepRepr_RepresentationContext>::DownCast(
        step.model->Value(i));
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
    occt = opencascade::handle<Geom_BSplineSurface>::DownCast(StepToGeom::MakeBoundedSurface(entity));
  }
  if (occt.IsNull()) {
    return make_error(ErrorCode::InvalidInput,
                      where + ": OpenCASCADE could not build the surface (bad degrees, knots, "
                              "weights or control points)");
  }
  geometry::BSplineSurface surface = from_occt(*occt, unit->mm);
  for (const geometry::Vec3& point : surface.control_points()) {
    if (!point.allFinite()) return make_error(ErrorCode::InvalidInput, where + ": non-finite pole");
  }
  const int available = static_cast<int>(step.surfaces.size());
  LoadedSurface out{std::move(surface), index, available, "step", unit->name, unit->mm, ""};
  out.description = "surface " + std::to_string(index) + " of " + std::to_string(available) +
                    " (STEP " + label + " " + type + "), " +
                    (assumed ? "file declares no length unit, taken as mm"
                             : conversion_note(unit->name, unit->mm));
  return out;
}

// Runs `body` with OpenCASCADE locked and silent, turning its exceptions into errors.
template <typename T, typename Body>
Result<T> guarded(const std::filesystem::path& file, const char* format, Body&& body) {
  try {
    OcctSession session;
    return body();
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput, file.string() + ": cannot read the " + format +
                                                   " file: " + e.GetMessageString());
  } catch (const std::exception& e) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": cannot read the " + format + " file: " + e.what());
  }
}

}  // namespace

Error index_out_of_range(const std::filesystem::path& file, int index, int available) {
  std::string message = file.string() + ": no B-spline surface with index " +
                        std::to_string(index) + ": the file has " + std::to_string(available) +
                        (available == 1 ? " B-spline surface" : " B-spline surfaces");
  if (available > 0) message += " (indices 0 to " + std::to_string(available - 1) + ")";
  return Error{ErrorCode::NotFound, message};
}

Result<LoadedSurface> read_iges(const std::filesystem::path& file, int surface_index) {
  return guarded<LoadedSurface>(file, "IGES", [&]() -> Result<LoadedSurface> {
    auto iges = open_iges(file);
    if (!iges) return tl::unexpected(iges.error());
    const int available = static_cast<int>(iges->surfaces.size());
    if (surface_index < 0 || surface_index >= available) {
      return tl::unexpected(index_out_of_range(file, surface_index, available));
    }
    return convert_iges(*iges, surface_index, file);
  });
}

Result<int> count_iges(const std::filesystem::path& file) {
  return guarded<int>(file, "IGES", [&]() -> Result<int> {
    auto iges = open_iges(file);
    if (!iges) return tl::unexpected(iges.error());
    return static_cast<int>(iges->surfaces.size());
  });
}

Result<LoadedSurface> read_step(const std::filesystem::path& file, int surface_index) {
  return guarded<LoadedSurface>(file, "STEP", [&]() -> Result<LoadedSurface> {
    auto step = open_step(file);
    if (!step) return tl::unexpected(step.error());
    const int available = static_cast<int>(step->surfaces.size());
    if (surface_index < 0 || surface_index >= available) {
      return tl::unexpected(index_out_of_range(file, surface_index, available));
    }
    return convert_step(*step, surface_index, file);
  });
}

Result<int> count_step(const std::filesystem::path& file) {
  return guarded<int>(file, "STEP", [&]() -> Result<int> {
    auto step = open_step(file);
    if (!step) return tl::unexpected(step.error());
    return static_cast<int>(step->surfaces.size());
  });
}

}  // namespace hullform::io::detail
