// IGES and STEP design surfaces through OpenCASCADE.
//
// Units are handled here, not by OpenCASCADE: nothing is "transferred" (no TransferRoots, so
// xstep.cascade.unit and the reader's unit conversion never run). IGES poles come straight
// from the type-128 entity's parameter data; STEP poles come from StepToGeom with its global
// length factor pinned to 1. The file's declared unit is then applied once, here, as an exact
// factor to millimetres.

#include <fcntl.h>
#include <unistd.h>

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
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "child_process.hpp"
#include "file_util.hpp"
#include "hullform/io/occt_surface.hpp"
#include "occt_knots.hpp"
#include "surface_formats.hpp"

namespace hullform::io::detail {
namespace {

// === OpenCASCADE session: one at a time, and silent

std::mutex& occt_mutex() {
  static std::mutex mutex;
  return mutex;
}

// Removes the default messenger's printers (which write to stdout) while a file is read and
// restores them afterwards; in-process it also holds the OpenCASCADE lock.
class OcctSession {
 public:
  explicit OcctSession(bool lock) {
    if (lock) lock_ = std::unique_lock<std::mutex>(occt_mutex());
    Message_SequenceOfPrinters& printers = Message::DefaultMessenger()->ChangePrinters();
    saved_ = printers;
    printers.Clear();
  }
  OcctSession(const OcctSession&) = delete;
  OcctSession& operator=(const OcctSession&) = delete;
  ~OcctSession() { Message::DefaultMessenger()->ChangePrinters() = saved_; }

 private:
  std::unique_lock<std::mutex> lock_;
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
    return make_error(ErrorCode::IoError,
                      file.string() + ": cannot open: " + std::generic_category().message(err));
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
    detail::split_knots(knots_u, ku, mu);
    detail::split_knots(knots_v, kv, mv);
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
    case 1:
      return IgesUnit{"in", 25.4};
    case 2:
      return IgesUnit{"mm", 1.0};
    case 4:
      return IgesUnit{"ft", 304.8};
    case 5:
      return IgesUnit{"mi", 1609344.0};
    case 6:
      return IgesUnit{"m", 1000.0};
    case 7:
      return IgesUnit{"km", 1000000.0};
    case 8:
      return IgesUnit{"mil", 0.0254};
    case 9:
      return IgesUnit{"um", 0.001};
    case 10:
      return IgesUnit{"cm", 10.0};
    case 11:
      return IgesUnit{"uin", 0.0000254};
    default:
      return std::nullopt;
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

// Checks the fixed-format structure of an IGES file (80-column records, sections S G D P T in
// order, the terminate section's counts, directory entries pointing inside the parameter
// section) before OpenCASCADE parses it: its parser is not safe on truncated or foreign files.
Result<void> check_iges_structure(std::string_view bytes, const std::filesystem::path& file) {
  const auto at = [&](std::size_t line) {
    return file.string() + ":" + std::to_string(line) + ": ";
  };
  const auto fail = [&](std::size_t line, const std::string& what) {
    return make_error(ErrorCode::InvalidInput, at(line) + what);
  };
  if (bytes.empty()) return make_error(ErrorCode::InvalidInput, file.string() + ": empty file");
  constexpr std::string_view kSections = "SGDPT";
  std::vector<std::string_view> lines;
  std::vector<char> section;
  std::size_t counts[5] = {0, 0, 0, 0, 0};
  std::size_t current = 0;
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    std::size_t end = bytes.find('\n', pos);
    if (end == std::string_view::npos) end = bytes.size();
    std::string_view line = bytes.substr(pos, end - pos);
    pos = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::size_t number = lines.size() + 1;
    if (line.empty() && pos >= bytes.size()) break;
    if (line.size() < 73 && pos >= bytes.size() && number > 1) {
      return fail(number, "truncated IGES file: the last line is cut short (" +
                              std::to_string(line.size()) + " of 80 columns)");
    }
    if (line.size() < 73 || line.size() > 80) {
      return fail(number, "expected an 80-column IGES record, found " +
                              std::to_string(line.size()) +
                              " characters (not an IGES file, "
                              "or a compressed/binary one, which is not supported)");
    }
    const char letter = line[72];
    const std::size_t kind = kSections.find(letter);
    if (kind == std::string_view::npos) {
      return fail(number, "expected a section letter (S, G, D, P or T) in column 73, found " +
                              quoted_excerpt(std::string_view(&line[72], 1)));
    }
    if (kind < current) {
      return fail(number, std::string("expected the ") + kSections[current] +
                              " section or a later one, found a line of section " + letter);
    }
    if (counts[4] > 0) return fail(number, "expected the end of the file after the T line");
    current = kind;
    ++counts[kind];
    lines.push_back(line);
    section.push_back(letter);
  }
  if (counts[4] != 1) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": truncated IGES file: no terminate (T) line at the end");
  }
  const std::string_view t = lines.back();
  const auto field = [](std::string_view line, std::size_t column, std::size_t width, long& value) {
    std::string_view f = line.substr(column, width);
    while (!f.empty() && f.front() == ' ') f.remove_prefix(1);
    while (!f.empty() && f.back() == ' ') f.remove_suffix(1);
    value = 0;
    if (f.empty()) return true;
    const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), value);
    return ec == std::errc() && end == f.data() + f.size();
  };
  for (std::size_t k = 0; k < 4; ++k) {
    long declared = 0;
    if (t[k * 8] != kSections[k] || !field(t, k * 8 + 1, 7, declared) ||
        declared != static_cast<long>(counts[k])) {
      return fail(lines.size(),
                  std::string("the terminate line does not match the file: section ") +
                      kSections[k] + " has " + std::to_string(counts[k]) +
                      " lines (truncated or edited file?)");
    }
  }
  if (counts[1] == 0) return fail(lines.size(), "expected a global (G) section");
  if (counts[2] % 2 != 0) {
    return fail(counts[0] + counts[1] + counts[2],
                "expected directory entries of two lines each, found an odd number of D lines");
  }
  const std::size_t d_first = counts[0] + counts[1];  // index of the first D line
  const std::size_t p_first = d_first + counts[2];
  const long p_count = static_cast<long>(counts[3]);
  for (std::size_t d = 0; d < counts[2]; d += 2) {
    const std::string_view one = lines[d_first + d];
    const std::string_view two = lines[d_first + d + 1];
    const std::size_t line_number = d_first + d + 1;
    long type = 0, type2 = 0, pointer = 0, param_lines = 0;
    if (one.size() < 16 || two.size() < 32 || !field(one, 0, 8, type) || !field(two, 0, 8, type2) ||
        !field(one, 8, 8, pointer) || !field(two, 24, 8, param_lines)) {
      return fail(line_number,
                  "expected a directory entry (entity type, parameter pointer, "
                  "line count in 8-column fields)");
    }
    if (type != type2) {
      return fail(line_number,
                  "the two lines of this directory entry name different entity "
                  "types (" +
                      std::to_string(type) + ", " + std::to_string(type2) + ")");
    }
    if (type == 0) continue;  // null entity
    if (pointer < 1 || param_lines < 1 || pointer + param_lines - 1 > p_count) {
      return fail(line_number,
                  "directory entry " + std::to_string(d + 1) + " (type " + std::to_string(type) +
                      ") points outside the parameter "
                      "section (lines " +
                      std::to_string(pointer) + " to " + std::to_string(pointer + param_lines - 1) +
                      " of " + std::to_string(p_count) + ")");
    }
    for (long k = pointer; k < pointer + param_lines; ++k) {
      const std::string_view pl = lines[p_first + static_cast<std::size_t>(k - 1)];
      long back = 0;
      if (pl.size() < 72 || !field(pl, 64, 8, back) || back != static_cast<long>(d + 1)) {
        return fail(p_first + static_cast<std::size_t>(k),
                    "expected parameter data of directory entry " + std::to_string(d + 1) +
                        " (columns 65-72)");
      }
    }
  }
  return {};
}

struct IgesFile {
  // The reader owns the work session; destroying it clears the model's global section.
  std::unique_ptr<IGESControl_Reader> reader;
  opencascade::handle<IGESData_IGESModel> model;
  std::vector<opencascade::handle<IGESGeom_BSplineSurface>> surfaces;  // directory order
};

Result<IgesFile> open_iges(const std::filesystem::path& file) {
  {
    auto input = InputFile::open(file);
    if (!input) return tl::unexpected(input.error());
    if (auto ok = check_iges_structure(input->bytes(), file); !ok)
      return tl::unexpected(ok.error());
  }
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
    return make_error(ErrorCode::Unsupported, file.string() + ": IGES global section: unit flag " +
                                                  std::to_string(flag) + " with unit name '" +
                                                  unit_name +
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

// Runs `body` with OpenCASCADE silent, turning its exceptions into errors.
template <typename T, typename Body>
Result<T> guarded(const std::filesystem::path& file, const char* format, bool lock, Body&& body) {
  try {
    OcctSession session(lock);
    return body();
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput, file.string() + ": cannot read the " + format +
                                                   " file: " + e.GetMessageString());
  } catch (const std::exception& e) {
    return make_error(ErrorCode::InvalidInput,
                      file.string() + ": cannot read the " + format + " file: " + e.what());
  } catch (...) {
    return make_error(ErrorCode::Internal,
                      file.string() + ": unknown exception reading the " + format + " file");
  }
}

// === Results across the process boundary

class WireOut {
 public:
  void i32(std::int32_t v) { raw(&v, sizeof v); }
  void f64(double v) { raw(&v, sizeof v); }
  void str(const std::string& v) {
    u64(v.size());
    bytes_ += v;
  }
  void f64s(const std::vector<double>& v) {
    u64(v.size());
    raw(v.data(), v.size() * sizeof(double));
  }
  void u64(std::uint64_t v) { raw(&v, sizeof v); }
  void raw(const void* p, std::size_t n) {
    if (n > 0) bytes_.append(static_cast<const char*>(p), n);
  }
  [[nodiscard]] std::string finish() {
    bytes_ += "HFEND";
    return std::move(bytes_);
  }

 private:
  std::string bytes_ = "HFWIRE1";
};

class WireIn {
 public:
  explicit WireIn(std::string_view bytes) : bytes_(bytes) {
    ok_ = take(7) == "HFWIRE1" && bytes_.size() >= 5 && bytes_.substr(bytes_.size() - 5) == "HFEND";
    if (ok_) bytes_.remove_suffix(5);
  }
  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] bool done() const { return ok_ && bytes_.empty(); }
  std::int32_t i32() { return pod<std::int32_t>(); }
  double f64() { return pod<double>(); }
  std::uint64_t u64() { return pod<std::uint64_t>(); }
  std::string str() {
    const std::uint64_t n = u64();
    if (!ok_ || n > bytes_.size()) return fail<std::string>();
    return std::string(take(static_cast<std::size_t>(n)));
  }
  std::vector<double> f64s() {
    const std::uint64_t n = u64();
    if (!ok_ || n > bytes_.size() / sizeof(double)) return fail<std::vector<double>>();
    std::vector<double> out(static_cast<std::size_t>(n));
    if (!out.empty()) {
      std::memcpy(out.data(), take(out.size() * sizeof(double)).data(),
                  out.size() * sizeof(double));
    }
    return out;
  }

 private:
  template <typename T>
  T fail() {
    ok_ = false;
    return T{};
  }
  template <typename T>
  T pod() {
    if (!ok_ || bytes_.size() < sizeof(T)) return fail<T>();
    T v;
    std::memcpy(&v, take(sizeof(T)).data(), sizeof(T));
    return v;
  }
  std::string_view take(std::size_t n) {
    if (n > bytes_.size()) {
      ok_ = false;
      return {};
    }
    const std::string_view out = bytes_.substr(0, n);
    bytes_.remove_prefix(n);
    return out;
  }

  std::string_view bytes_;
  bool ok_ = true;
};

void encode_error(WireOut& out, const Error& error) {
  out.i32(0);
  out.i32(static_cast<std::int32_t>(error.code));
  out.str(error.message);
}

std::string encode(const Result<int>& result) {
  WireOut out;
  if (!result) {
    encode_error(out, result.error());
  } else {
    out.i32(1);
    out.i32(*result);
  }
  return out.finish();
}

std::string encode(const Result<LoadedSurface>& result) {
  WireOut out;
  if (!result) {
    encode_error(out, result.error());
    return out.finish();
  }
  const LoadedSurface& l = *result;
  const geometry::BSplineSurface& s = l.surface;
  out.i32(1);
  out.i32(s.degree_u());
  out.i32(s.degree_v());
  out.i32(s.count_u());
  out.i32(s.count_v());
  out.f64s(s.knots_u());
  out.f64s(s.knots_v());
  out.u64(s.control_points().size());
  for (const geometry::Vec3& p : s.control_points()) out.raw(p.data(), 3 * sizeof(double));
  out.f64s(s.weights());
  out.i32(l.index);
  out.i32(l.available);
  out.str(l.source_format);
  out.str(l.source_unit);
  out.f64(l.scale_to_mm);
  out.str(l.description);
  return out.finish();
}

template <typename T>
Result<T> decode(std::string_view bytes, const std::filesystem::path& file);

Error garbled(const std::filesystem::path& file) {
  return Error{ErrorCode::Internal, file.string() + ": the reader process sent a garbled answer"};
}

template <>
Result<int> decode<int>(std::string_view bytes, const std::filesystem::path& file) {
  WireIn in(bytes);
  const std::int32_t ok = in.i32();
  if (ok == 0) {
    const auto code = static_cast<ErrorCode>(in.i32());
    std::string message = in.str();
    if (!in.done()) return tl::unexpected(garbled(file));
    return make_error(code, std::move(message));
  }
  const std::int32_t count = in.i32();
  if (!in.done()) return tl::unexpected(garbled(file));
  return count;
}

template <>
Result<LoadedSurface> decode<LoadedSurface>(std::string_view bytes,
                                            const std::filesystem::path& file) {
  WireIn in(bytes);
  const std::int32_t ok = in.i32();
  if (ok == 0) {
    const auto code = static_cast<ErrorCode>(in.i32());
    std::string message = in.str();
    if (!in.done()) return tl::unexpected(garbled(file));
    return make_error(code, std::move(message));
  }
  const int p = in.i32(), q = in.i32(), n_u = in.i32(), n_v = in.i32();
  std::vector<double> knots_u = in.f64s();
  std::vector<double> knots_v = in.f64s();
  const std::uint64_t count = in.u64();
  std::vector<geometry::Vec3> points;
  if (in.ok() && count <= bytes.size() / 24) {
    points.reserve(static_cast<std::size_t>(count));
    for (std::uint64_t k = 0; k < count && in.ok(); ++k) {
      const double x = in.f64(), y = in.f64(), z = in.f64();
      points.emplace_back(x, y, z);
    }
  }
  std::vector<double> weights = in.f64s();
  const int index = in.i32(), available = in.i32();
  std::string format = in.str(), unit = in.str();
  const double scale = in.f64();
  std::string description = in.str();
  if (!in.done() || points.size() != count ||
      geometry::BSplineSurface::check_definition(p, q, knots_u, knots_v, n_u, n_v, points,
                                                 weights)) {
    return tl::unexpected(garbled(file));
  }
  return LoadedSurface{geometry::BSplineSurface(p, q, std::move(knots_u), std::move(knots_v), n_u,
                                                n_v, std::move(points), std::move(weights)),
                       index,
                       available,
                       std::move(format),
                       std::move(unit),
                       scale,
                       std::move(description)};
}

// HULLFORM_OCCT_IN_PROCESS=1 runs OpenCASCADE in this process (for debugging it).
bool in_process() {
  const char* value = std::getenv("HULLFORM_OCCT_IN_PROCESS");
  return value != nullptr && *value != '\0' && std::string_view(value) != "0";
}

constexpr std::chrono::seconds kReaderTimeout{600};

// Runs `body` (which uses OpenCASCADE) in a child process: OpenCASCADE's IGES parser can crash
// on damaged files and keeps static state that makes a later read crash, so it never runs in
// the caller's process.
template <typename T, typename Body>
Result<T> isolated(const std::filesystem::path& file, const char* format, Body&& body) {
  if (auto ok = check_readable(file); !ok) return tl::unexpected(ok.error());
  if (in_process()) return guarded<T>(file, format, true, body);
  std::lock_guard<std::mutex> lock(occt_mutex());  // no other io thread inside OpenCASCADE
  auto bytes = run_in_child([&]() { return encode(guarded<T>(file, format, false, body)); },
                            kReaderTimeout, file.string() + ": reading the " + format + " file");
  if (!bytes) return tl::unexpected(bytes.error());
  return decode<T>(*bytes, file);
}

}  // namespace

Error index_out_of_range(const std::filesystem::path& file, int index, int available) {
  std::string message = file.string() + ": no B-spline surface with index " +
                        std::to_string(index) + ": the file has " + std::to_string(available) +
                        (available == 1 ? " B-spline surface" : " B-spline surfaces");
  if (available > 0) message += " (indices 0 to " + std::to_string(available - 1) + ")";
  return Error{ErrorCode::NotFound, message};
}

namespace {

// Surface `surface_index` of a CAD file: open it with `open` (IGES or STEP), check the index,
// convert with `convert` — all inside the OpenCASCADE guard.
template <typename Open, typename Convert>
Result<LoadedSurface> read_cad(const std::filesystem::path& file, const char* format,
                               int surface_index, Open open, Convert convert) {
  return isolated<LoadedSurface>(file, format, [&]() -> Result<LoadedSurface> {
    auto opened = open(file);
    if (!opened) return tl::unexpected(opened.error());
    const int available = static_cast<int>(opened->surfaces.size());
    if (surface_index < 0 || surface_index >= available) {
      return tl::unexpected(index_out_of_range(file, surface_index, available));
    }
    return convert(*opened, surface_index, file);
  });
}

template <typename Open>
Result<int> count_cad(const std::filesystem::path& file, const char* format, Open open) {
  return isolated<int>(file, format, [&]() -> Result<int> {
    auto opened = open(file);
    if (!opened) return tl::unexpected(opened.error());
    return static_cast<int>(opened->surfaces.size());
  });
}

}  // namespace

Result<LoadedSurface> read_iges(const std::filesystem::path& file, int surface_index) {
  return read_cad(file, "IGES", surface_index, open_iges, convert_iges);
}

Result<int> count_iges(const std::filesystem::path& file) {
  return count_cad(file, "IGES", open_iges);
}

Result<LoadedSurface> read_step(const std::filesystem::path& file, int surface_index) {
  return read_cad(file, "STEP", surface_index, open_step, convert_step);
}

Result<int> count_step(const std::filesystem::path& file) {
  return count_cad(file, "STEP", open_step);
}

}  // namespace hullform::io::detail
