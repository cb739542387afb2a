// IGES design surfaces (entity 128) through OpenCASCADE's IGES parser. The file's structure is
// checked before OpenCASCADE sees it; poles come straight from the entity's parameter data and
// are scaled once by the global section's unit.

#include <IGESControl_Reader.hxx>
#include <IGESData_GlobalSection.hxx>
#include <IGESData_IGESModel.hxx>
#include <IGESGeom_BSplineSurface.hxx>
#include <Standard_Failure.hxx>
#include <TColStd_Array1OfInteger.hxx>
#include <TColStd_Array1OfReal.hxx>
#include <TColStd_Array2OfReal.hxx>
#include <TColgp_Array2OfPnt.hxx>
#include <TCollection_HAsciiString.hxx>
#include <array>
#include <charconv>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "file_util.hpp"
#include "occt_surface.hpp"
#include "surface_cad.hpp"
#include "surface_formats.hpp"

namespace hullform::io::detail {
namespace {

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
    split_knots(knots_u, ku, mu);
    split_knots(knots_v, kv, mv);
    opencascade::handle<Geom_BSplineSurface> occt =
        weights.empty() ? new Geom_BSplineSurface(poles, ku, kv, mu, mv, p, q)
                        : new Geom_BSplineSurface(poles, w, ku, kv, mu, mv, p, q);
    auto surface = from_occt(*occt, 1.0);
    if (!surface) return make_error(surface.error().code, where + ": " + surface.error().message);
    return surface;
  } catch (const Standard_Failure& e) {
    return make_error(ErrorCode::InvalidInput,
                      where + ": invalid surface: " + e.GetMessageString());
  }
}

struct IgesUnit {
  std::string name;
  double mm = 0;
};

// The global section's length units: unit flag (3 = "given by the unit name"), the name
// hullform reports, another spelling of the name a file may use, and the size in mm.
struct IgesUnitDefinition {
  int flag;
  std::string_view name;
  std::string_view other_name;
  double mm;
};

constexpr std::array<IgesUnitDefinition, 10> kIgesUnits{{{1, "in", "inch", 25.4},
                                                         {2, "mm", "", 1.0},
                                                         {4, "ft", "", 304.8},
                                                         {5, "mi", "", 1609344.0},
                                                         {6, "m", "", 1000.0},
                                                         {7, "km", "", 1000000.0},
                                                         {8, "mil", "", 0.0254},
                                                         {9, "um", "micron", 0.001},
                                                         {10, "cm", "", 10.0},
                                                         {11, "uin", "", 0.0000254}}};

std::optional<IgesUnit> iges_unit_from_flag(int flag) {
  for (const IgesUnitDefinition& unit : kIgesUnits) {
    if (unit.flag == flag) return IgesUnit{std::string(unit.name), unit.mm};
  }
  return std::nullopt;
}

// Unit names are matched without case (files write them in upper case).
std::optional<IgesUnit> iges_unit_from_name(const std::string& raw) {
  const std::string name = upper(raw);
  for (const IgesUnitDefinition& unit : kIgesUnits) {
    if (name == upper(std::string(unit.name)) ||
        (!unit.other_name.empty() && name == upper(std::string(unit.other_name)))) {
      return IgesUnit{std::string(unit.name), unit.mm};
    }
  }
  return std::nullopt;
}

// What the reader accepts, for the message about a unit it does not know.
std::string accepted_iges_units() {
  std::vector<std::string> flags, names;
  for (const IgesUnitDefinition& unit : kIgesUnits) {
    flags.push_back(std::to_string(unit.flag));
    names.push_back(upper(std::string(unit.name)));
    if (!unit.other_name.empty()) names.push_back(upper(std::string(unit.other_name)));
  }
  const auto list = [](const std::vector<std::string>& items) {
    return one_of(std::vector<std::string_view>(items.begin(), items.end()));
  };
  return "unit flag " + list(flags) + "; or unit flag 3 with unit name " + list(names);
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
    return make_error(ErrorCode::Unsupported,
                      file.string() + ": IGES global section: unit flag " + std::to_string(flag) +
                          " with unit name " + quoted_excerpt(unit_name) +
                          " is not a length unit hullform knows (expected " +
                          accepted_iges_units() + ")");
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

}  // namespace

Result<LoadedSurface> read_iges(const std::filesystem::path& file, int surface_index) {
  return read_cad(file, "IGES", surface_index, open_iges, convert_iges);
}

Result<int> count_iges(const std::filesystem::path& file) {
  return count_cad(file, "IGES", open_iges);
}

}  // namespace hullform::io::detail
