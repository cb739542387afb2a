// IGES and STEP design surfaces: the public hull files load with the right counts, net sizes
// and millimetre coordinates (the file's numbers x 1000); STEP files written by OpenCASCADE
// in mm, m and inches come back in mm; errors are specific and OpenCASCADE stays silent.

#include <gtest/gtest.h>

#include <BRepBuilderAPI_MakeFace.hxx>
#include <BRep_Builder.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <IGESControl_Controller.hxx>
#include <IGESControl_Writer.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <STEPControl_Controller.hxx>
#include <STEPControl_Writer.hxx>
#include <TopoDS_Compound.hxx>
#include <TopoDS_Face.hxx>
#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "hullform/io/surface_file.hpp"
#include "io_test_support.hpp"
#include "occt_surface.hpp"

namespace hullform::io {
namespace {

using test::error_of;
using test::sample_surface;
using test::TempDir;

const std::filesystem::path kShared = HULLFORM_HULL_DATA_DIR;

// === The raw numbers of an IGES entity, read without OpenCASCADE

// The parameter data of the entity at directory entry `de`, split at ',' and ';'.
std::vector<double> raw_iges_parameters(const std::filesystem::path& file, int de) {
  std::ifstream in(file);
  std::string line, data;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.size() < 73 || line[72] != 'P') continue;
    if (std::atoi(line.substr(64, 8).c_str()) != de) continue;
    data += line.substr(0, 64);
  }
  std::vector<double> out;
  std::string field;
  for (char c : data) {
    if (c == ',' || c == ';') {
      for (char& d : field) {
        if (d == 'D' || d == 'd') d = 'E';
      }
      out.push_back(std::strtod(field.c_str(), nullptr));
      field.clear();
      if (c == ';') break;
    } else if (c != ' ') {
      field.push_back(c);
    }
  }
  return out;
}

struct RawSurface {
  int n_u = 0, n_v = 0, p = 0, q = 0;
  std::vector<double> knots_u, knots_v;
  std::vector<geometry::Vec3> poles;  // row-major, u-index major (hullform's layout)
};

RawSurface raw_surface(const std::filesystem::path& file, int de) {
  const std::vector<double> v = raw_iges_parameters(file, de);
  RawSurface s;
  EXPECT_EQ(v.at(0), 128.0);
  const int k1 = static_cast<int>(v.at(1)), k2 = static_cast<int>(v.at(2));
  s.p = static_cast<int>(v.at(3));
  s.q = static_cast<int>(v.at(4));
  s.n_u = k1 + 1;
  s.n_v = k2 + 1;
  std::size_t at = 10;
  for (int i = 0; i < s.n_u + s.p + 1; ++i) s.knots_u.push_back(v.at(at++));
  for (int i = 0; i < s.n_v + s.q + 1; ++i) s.knots_v.push_back(v.at(at++));
  at += static_cast<std::size_t>(s.n_u * s.n_v);  // weights
  s.poles.resize(static_cast<std::size_t>(s.n_u * s.n_v));
  for (int j = 0; j < s.n_v; ++j) {  // IGES: first index varies fastest
    for (int i = 0; i < s.n_u; ++i) {
      s.poles[static_cast<std::size_t>(i * s.n_v + j)] =
          geometry::Vec3(v.at(at), v.at(at + 1), v.at(at + 2));
      at += 3;
    }
  }
  return s;
}

// === IGES

struct HullFile {
  const char* name;
  int count;
  std::vector<int> des;                      // directory entries of the 128 entities
  std::vector<std::pair<int, int>> nets;     // n_u x n_v
  std::vector<std::pair<int, int>> degrees;  // p, q
};

class SurfaceIgesHull : public ::testing::TestWithParam<HullFile> {};

TEST_P(SurfaceIgesHull, LoadsEverySurfaceInMillimetres) {
  const HullFile& hull = GetParam();
  const auto file = kShared / hull.name;
  auto count = count_surfaces(file);
  ASSERT_TRUE(count) << error_of(count);
  EXPECT_EQ(*count, hull.count);
  for (int k = 0; k < hull.count; ++k) {
    SCOPED_TRACE(std::string(hull.name) + " surface " + std::to_string(k));
    auto loaded = read_surface(file, k);
    ASSERT_TRUE(loaded) << error_of(loaded);
    const auto ku = static_cast<std::size_t>(k);
    EXPECT_EQ(loaded->index, k);
    EXPECT_EQ(loaded->available, hull.count);
    EXPECT_EQ(loaded->source_format, "iges");
    EXPECT_EQ(loaded->source_unit, "m");
    EXPECT_EQ(loaded->scale_to_mm, 1000.0);
    EXPECT_EQ(loaded->description, "surface " + std::to_string(k) + " of " +
                                       std::to_string(hull.count) + " (IGES entity 128, DE " +
                                       std::to_string(hull.des[ku]) +
                                       "), file unit m, converted to mm");
    const geometry::BSplineSurface& s = loaded->surface;
    EXPECT_EQ(std::make_pair(s.count_u(), s.count_v()), hull.nets[ku]);
    EXPECT_EQ(std::make_pair(s.degree_u(), s.degree_v()), hull.degrees[ku]);
    EXPECT_FALSE(s.is_rational());

    const RawSurface raw = raw_surface(file, hull.des[ku]);
    ASSERT_EQ(raw.n_u, s.count_u());
    ASSERT_EQ(raw.n_v, s.count_v());
    for (std::size_t i = 0; i < raw.knots_u.size(); ++i) {
      EXPECT_DOUBLE_EQ(s.knots_u()[i], raw.knots_u[i]);
    }
    for (std::size_t i = 0; i < raw.knots_v.size(); ++i) {
      EXPECT_DOUBLE_EQ(s.knots_v()[i], raw.knots_v[i]);
    }
    for (std::size_t i = 0; i < raw.poles.size(); ++i) {
      const geometry::Vec3 expected = raw.poles[i] * 1000.0;
      EXPECT_LE((s.control_points()[i] - expected).norm(), 1e-9 * (1 + expected.norm()))
          << "pole " << i << ": " << s.control_points()[i].transpose() << " vs "
          << expected.transpose();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    SurfaceIges, SurfaceIgesHull,
    ::testing::Values(
        HullFile{
            "ship_5415.igs", 3, {1, 5, 9}, {{19, 14}, {16, 10}, {8, 8}}, {{3, 3}, {3, 3}, {3, 3}}},
        HullFile{"ship_part4.igs",
                 6,
                 {1, 3, 5, 7, 9, 11},
                 std::vector<std::pair<int, int>>(6, {4, 4}),
                 std::vector<std::pair<int, int>>(6, {3, 3})},
        HullFile{"wavebem_wigley.iges", 1, {3}, {{4, 11}}, {{3, 4}}},
        HullFile{"wavebem_series_60.iges", 1, {3}, {{18, 54}}, {{3, 3}}}),
    [](const ::testing::TestParamInfo<HullFile>& param_info) {
      std::string name = std::filesystem::path(param_info.param.name).stem().string();
      std::replace(name.begin(), name.end(), '.', '_');
      return name;
    });

TEST(SurfaceIges, ShipPart4IsTheMidBodyInMillimetres) {
  // README: x 129.1-180.7 m, half-beam 23.1 m, depth 26 m.
  geometry::Box3 box;
  for (int k = 0; k < 6; ++k) {
    auto loaded = read_surface(kShared / "ship_part4.igs", k);
    ASSERT_TRUE(loaded) << error_of(loaded);
    EXPECT_EQ(loaded->surface.knots_u(), (std::vector<double>{0, 0, 0, 0, 1, 1, 1, 1}));
    const geometry::Box3 b = loaded->surface.control_box();
    box.extend(b.min);
    box.extend(b.max);
  }
  EXPECT_NEAR(box.min.x(), 129100.0, 1.0);
  EXPECT_NEAR(box.max.x(), 180700.0, 1.0);
  EXPECT_NEAR(box.max.y(), 23100.0, 1.0);
  EXPECT_NEAR(box.max.z(), 26000.0, 1.0);
}

TEST(SurfaceIges, IndexOutOfRangeIsNotFoundAndSaysHowMany) {
  for (const int index : {3, 17, -1}) {
    auto loaded = read_surface(kShared / "ship_5415.igs", index);
    ASSERT_FALSE(loaded);
    EXPECT_EQ(loaded.error().code, ErrorCode::NotFound);
    EXPECT_NE(loaded.error().message.find("the file has 3 B-spline surfaces (indices 0 to 2)"),
              std::string::npos)
        << loaded.error().message;
    EXPECT_NE(loaded.error().message.find("ship_5415.igs"), std::string::npos);
  }
}

TEST(SurfaceIges, OpenCascadeWritesNothingToStdout) {
  ::testing::internal::CaptureStdout();
  auto loaded = read_surface(kShared / "wavebem_series_60.iges", 0);
  auto count = count_surfaces(kShared / "ship_5415.igs");
  const std::string printed = ::testing::internal::GetCapturedStdout();
  EXPECT_TRUE(loaded) << error_of(loaded);
  EXPECT_TRUE(count) << error_of(count);
  EXPECT_EQ(printed, "");
}

TEST(SurfaceIges, ExtensionIsCaseInsensitive) {
  TempDir dir;
  std::filesystem::copy_file(kShared / "wavebem_wigley.iges", dir / "WIGLEY.IGS");
  auto loaded = read_surface(dir / "WIGLEY.IGS");
  ASSERT_TRUE(loaded) << error_of(loaded);
  EXPECT_EQ(loaded->surface.count_v(), 11);
}

TEST(SurfaceIges, MissingFileIsNotFound) {
  TempDir dir;
  auto loaded = read_surface(dir / "hull.igs");
  ASSERT_FALSE(loaded);
  EXPECT_EQ(loaded.error().code, ErrorCode::NotFound);
  EXPECT_NE(loaded.error().message.find("hull.igs"), std::string::npos);
}

TEST(SurfaceIges, DamagedAndForeignFilesGiveSpecificErrors) {
  TempDir dir;
  const std::string whole = test::read_file(kShared / "ship_5415.igs");
  struct Case {
    const char* name;
    std::string bytes;
    const char* expected;
  };
  const std::vector<Case> cases = {
      {"empty.igs", "", "empty.igs: empty file"},
      {"text.igs", "kind: bspline-surface\nunits: mm\n",
       "text.igs:1: expected an 80-column IGES record"},
      {"half.igs", whole.substr(0, whole.size() / 2),
       "truncated IGES file: the last line is cut short"},
      {"lines.igs", whole.substr(0, whole.find("-3.946432E-001,  0.000000E+000")),
       "truncated IGES file: no terminate (T) line"},
      {"no_tail.igs", whole.substr(0, whole.rfind("S      6G")), "truncated IGES file"},
      {"tail.igs", whole.substr(whole.find("128,  7,  7")), "tail.igs:"},
      {"edited.igs",
       whole.substr(0, whole.find("-3.946432E-001,  0.000000E+000")) +
           whole.substr(whole.find("0.000000, 10.000000, 0.000000, 11.000000;")),
       "the terminate line does not match the file: section P"},
  };
  for (const Case& c : cases) {
    test::write_file(dir / c.name, c.bytes);
    auto loaded = read_surface(dir / c.name);
    ASSERT_FALSE(loaded) << c.name;
    EXPECT_EQ(loaded.error().code, ErrorCode::InvalidInput) << loaded.error().message;
    EXPECT_NE(loaded.error().message.find(c.expected), std::string::npos)
        << "message: " << loaded.error().message << "\nexpected: " << c.expected;
    auto count = count_surfaces(dir / c.name);
    EXPECT_FALSE(count) << c.name;
  }
  // OpenCASCADE's IGES parser keeps static state: reading a damaged file could make the next
  // read crash. Each read runs in its own process, so a good file still loads afterwards.
  auto good = read_surface(kShared / "ship_5415.igs", 2);
  ASSERT_TRUE(good) << error_of(good);
  EXPECT_EQ(good->surface.count_u(), 8);
}

// ship_5415.igs with the unit of its global section (flag 6, name "M") replaced.
std::string with_iges_unit(std::string whole, int flag, const std::string& name) {
  const std::string unit = ",6,1HM,";
  const std::size_t at = whole.find(unit);
  EXPECT_NE(at, std::string::npos);
  if (at == std::string::npos) return whole;
  const std::size_t line = whole.rfind('\n', at) + 1;
  std::string data = whole.substr(line, 72);
  data.replace(at - line, unit.size(),
               "," + std::to_string(flag) + "," + std::to_string(name.size()) + "H" + name + ",");
  while (!data.empty() && data.back() == ' ') data.pop_back();
  EXPECT_LE(data.size(), 72u) << data;
  data.resize(72, ' ');
  return whole.replace(line, 72, data);
}

TEST(SurfaceIges, UnknownUnitMessageNamesTheUnitsThatLoad) {
  TempDir dir;
  const std::string whole = test::read_file(kShared / "ship_5415.igs");
  test::write_file(dir / "furlong.igs", with_iges_unit(whole, 3, "FURLONG"));
  auto refused = read_surface(dir / "furlong.igs");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::Unsupported);
  const std::string& message = refused.error().message;
  EXPECT_NE(message.find("furlong.igs: IGES global section: unit flag 3 with unit name 'FURLONG' "
                         "is not a length unit hullform knows (expected unit flag 1, 2, 4, 5, 6, "
                         "7, 8, 9, 10 or 11; or unit flag 3 with unit name IN, INCH, MM, FT, MI, "
                         "M, KM, MIL, UM, MICRON, CM or UIN)"),
            std::string::npos)
      << message;
  const std::vector<std::string> flags = test::listed_names(message, "(expected unit flag ");
  ASSERT_EQ(flags.size(), 10u);
  for (const std::string& flag : flags) {
    test::write_file(dir / "flag.igs", with_iges_unit(whole, std::stoi(flag), "M"));
    auto loaded = read_surface(dir / "flag.igs");
    EXPECT_TRUE(loaded) << "flag " << flag << ": " << error_of(loaded);
    if (loaded && flag == "1") {
      EXPECT_EQ(loaded->scale_to_mm, 25.4);
    }
  }
  const std::vector<std::string> all_names =
      test::listed_names(message, "or unit flag 3 with unit name ");
  ASSERT_EQ(all_names.size(), 12u);
  for (const std::string& name : all_names) {
    test::write_file(dir / "name.igs", with_iges_unit(whole, 3, name));
    auto loaded = read_surface(dir / "name.igs");
    EXPECT_TRUE(loaded) << "unit name " << name << ": " << error_of(loaded);
    if (loaded && name == "MICRON") {
      EXPECT_EQ(loaded->scale_to_mm, 0.001);
    }
  }
}

// A rational surface written by OpenCASCADE's IGES writer (entity 128) in `unit`; like the
// STEP writer below, it runs in a child process.
void write_iges(const std::filesystem::path& file, const geometry::BSplineSurface& surface,
                const char* unit) {
  auto done = detail::run_in_child(
      [&]() -> std::string {
        Message::DefaultMessenger()->ChangePrinters().Clear();
        IGESControl_Controller::Init();
        IGESControl_Writer writer(unit, 0);
        if (!writer.AddGeom(detail::to_occt(surface))) return "add";
        writer.ComputeModel();
        if (!writer.Write(file.c_str())) return "write";
        return "ok";
      },
      std::chrono::seconds(120), "write_iges");
  ASSERT_TRUE(done) << done.error().message;
  ASSERT_EQ(*done, "ok");
}

TEST(SurfaceIges, RationalSurfaceInInchesComesBackInMillimetres) {
  TempDir dir;
  const auto file = dir / "rational.igs";
  const geometry::BSplineSurface original = sample_surface(true);
  write_iges(file, original, "IN");
  auto loaded = read_surface(file);
  ASSERT_TRUE(loaded) << error_of(loaded);
  EXPECT_EQ(loaded->source_unit, "in");
  EXPECT_EQ(loaded->scale_to_mm, 25.4);
  EXPECT_EQ(loaded->description,
            "surface 0 of 1 (IGES entity 128, DE 1), file unit in, converted to mm");
  const geometry::BSplineSurface& s = loaded->surface;
  ASSERT_TRUE(s.is_rational());
  ASSERT_EQ(s.count_u(), original.count_u());
  ASSERT_EQ(s.count_v(), original.count_v());
  EXPECT_EQ(s.knots_u(), original.knots_u());
  for (std::size_t k = 0; k < s.control_points().size(); ++k) {
    EXPECT_LE((s.control_points()[k] - original.control_points()[k]).norm(), 1e-6) << k;
    EXPECT_NEAR(s.weights()[k], original.weights()[k], 1e-12) << k;
  }
}

// === STEP (written by OpenCASCADE in the test)

// Writes the surfaces as untrimmed faces of one compound, in `unit` ("MM", "M", "INCH"). The
// writer runs in a child process, like the readers: OpenCASCADE's one-time registries would
// otherwise show up as leaks in sanitizer builds, and its statistics on stdout.
void write_step(const std::filesystem::path& file,
                const std::vector<geometry::BSplineSurface>& surfaces, const char* unit) {
  auto done = detail::run_in_child(
      [&]() -> std::string {
        Message::DefaultMessenger()->ChangePrinters().Clear();
        STEPControl_Controller::Init();  // registers the write.step.* parameters
        if (!Interface_Static::SetCVal("write.step.unit", unit)) return "bad unit";
        BRep_Builder builder;
        TopoDS_Compound compound;
        builder.MakeCompound(compound);
        for (const geometry::BSplineSurface& s : surfaces) {
          builder.Add(compound, BRepBuilderAPI_MakeFace(detail::to_occt(s), 1e-7).Face());
        }
        STEPControl_Writer writer;
        if (writer.Transfer(compound, STEPControl_AsIs) != IFSelect_RetDone) return "transfer";
        if (writer.Write(file.c_str()) != IFSelect_RetDone) return "write";
        return "ok";
      },
      std::chrono::seconds(120), "write_step");
  ASSERT_TRUE(done) << done.error().message;
  ASSERT_EQ(*done, "ok");
}

::testing::AssertionResult close_definition(const geometry::BSplineSurface& a,
                                            const geometry::BSplineSurface& b, double tol_mm) {
  if (a.count_u() != b.count_u() || a.count_v() != b.count_v() || a.degree_u() != b.degree_u() ||
      a.degree_v() != b.degree_v()) {
    return ::testing::AssertionFailure() << "shape of the definition differs";
  }
  for (std::size_t i = 0; i < a.knots_u().size(); ++i) {
    if (std::abs(a.knots_u()[i] - b.knots_u()[i]) > 1e-12) {
      return ::testing::AssertionFailure() << "knot u " << i;
    }
  }
  for (std::size_t i = 0; i < a.control_points().size(); ++i) {
    const double gap = (a.control_points()[i] - b.control_points()[i]).norm();
    if (gap > tol_mm) return ::testing::AssertionFailure() << "pole " << i << " off by " << gap;
  }
  for (int i = 0; i < a.count_u(); ++i) {
    for (int j = 0; j < a.count_v(); ++j) {
      if (std::abs(a.weight(i, j) - b.weight(i, j)) > 1e-12) {
        return ::testing::AssertionFailure() << "weight " << i << "," << j;
      }
    }
  }
  return ::testing::AssertionSuccess();
}

// The entity number N in a description "... (STEP #N ...", or -1.
int step_label(const std::string& description) {
  const auto at = description.find("STEP #");
  if (at == std::string::npos) return -1;
  return std::atoi(description.c_str() + at + 6);
}

struct StepUnit {
  const char* writer_unit;
  const char* unit;
  double scale;
};

class SurfaceStepUnits : public ::testing::TestWithParam<StepUnit> {};

TEST_P(SurfaceStepUnits, ComesBackInMillimetres) {
  TempDir dir;
  const auto file = dir / "plate.stp";
  const geometry::BSplineSurface original = sample_surface(true);
  write_step(file, {original}, GetParam().writer_unit);
  ::testing::internal::CaptureStdout();
  auto loaded = read_surface(file);
  EXPECT_EQ(::testing::internal::GetCapturedStdout(), "");
  ASSERT_TRUE(loaded) << error_of(loaded);
  EXPECT_EQ(loaded->source_format, "step");
  EXPECT_EQ(loaded->source_unit, GetParam().unit);
  EXPECT_EQ(loaded->scale_to_mm, GetParam().scale);
  EXPECT_EQ(loaded->available, 1);
  EXPECT_TRUE(close_definition(original, loaded->surface, 1e-9 * 500)) << loaded->description;
  const std::string& d = loaded->description;
  EXPECT_EQ(d.rfind("surface 0 of 1 (STEP #", 0), 0u) << d;
  EXPECT_GT(step_label(d), 0) << d;
  const std::string tail = std::string(" rational B_SPLINE_SURFACE), file unit ") +
                           GetParam().unit + (GetParam().scale == 1.0 ? "" : ", converted to mm");
  EXPECT_TRUE(d.size() > tail.size() && d.compare(d.size() - tail.size(), tail.size(), tail) == 0)
      << d;
}

INSTANTIATE_TEST_SUITE_P(SurfaceStep, SurfaceStepUnits,
                         ::testing::Values(StepUnit{"MM", "mm", 1.0}, StepUnit{"M", "m", 1000.0},
                                           StepUnit{"INCH", "in", 25.4},
                                           StepUnit{"CM", "cm", 10.0}),
                         [](const ::testing::TestParamInfo<StepUnit>& param_info) {
                           return std::string(param_info.param.writer_unit);
                         });

TEST(SurfaceStep, CountsSurfacesInFileOrderAndChecksTheIndex) {
  TempDir dir;
  const auto file = dir / "two.STEP";
  const geometry::BSplineSurface small(2, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 0, 1, 1, 1}, 3, 3,
                                       {{0, 0, 0},
                                        {0, 50, 2},
                                        {0, 100, 0},
                                        {50, 0, 3},
                                        {50, 50, 8},
                                        {50, 100, 1},
                                        {100, 0, 0},
                                        {100, 50, 4},
                                        {100, 100, 0}});
  write_step(file, {sample_surface(), small}, "MM");
  auto count = count_surfaces(file);
  ASSERT_TRUE(count) << error_of(count);
  ASSERT_EQ(*count, 2);
  std::vector<int> labels;
  std::vector<int> sizes;
  for (int k = 0; k < 2; ++k) {
    auto loaded = read_surface(file, k);
    ASSERT_TRUE(loaded) << error_of(loaded);
    sizes.push_back(loaded->surface.count_u() * 10 + loaded->surface.count_v());
    labels.push_back(step_label(loaded->description));
    ASSERT_GT(labels.back(), 0) << loaded->description;
  }
  EXPECT_LT(labels[0], labels[1]);  // file order
  std::sort(sizes.begin(), sizes.end());
  EXPECT_EQ(sizes, (std::vector<int>{33, 54}));
  auto beyond = read_surface(file, 2);
  ASSERT_FALSE(beyond);
  EXPECT_EQ(beyond.error().code, ErrorCode::NotFound);
  EXPECT_NE(beyond.error().message.find("the file has 2 B-spline surfaces"), std::string::npos)
      << beyond.error().message;
}

TEST(SurfaceStep, ShippedFixtureHasTwoPatchesInMetres) {
  const auto file = std::filesystem::path(HULLFORM_TEST_DATA_DIR) / "two_patches_m.stp";
  auto count = count_surfaces(file);
  ASSERT_TRUE(count) << error_of(count);
  EXPECT_EQ(*count, 2);
  for (int k = 0; k < 2; ++k) {
    auto loaded = read_surface(file, k);
    ASSERT_TRUE(loaded) << error_of(loaded);
    EXPECT_EQ(loaded->source_unit, "m");
    EXPECT_EQ(loaded->scale_to_mm, 1000.0);
    EXPECT_TRUE(close_definition(sample_surface(k == 1), loaded->surface, 1e-6))
        << loaded->description;
  }
}

TEST(SurfaceStep, TruncatedFilesFailCleanly) {
  TempDir dir;
  write_step(dir / "whole.stp", {sample_surface()}, "M");
  const std::string whole = test::read_file(dir / "whole.stp");
  for (const std::size_t cut : {whole.size() / 4, whole.size() / 2, whole.size() - 30}) {
    const auto file = dir / ("cut" + std::to_string(cut) + ".stp");
    test::write_file(file, whole.substr(0, cut));
    auto loaded = read_surface(file);
    if (loaded) continue;  // OpenCASCADE may still find the surface in what is left
    EXPECT_TRUE(loaded.error().code == ErrorCode::InvalidInput ||
                loaded.error().code == ErrorCode::NotFound)
        << loaded.error().message;
    EXPECT_NE(loaded.error().message.find(file.filename().string()), std::string::npos)
        << loaded.error().message;
  }
  auto good = read_surface(dir / "whole.stp");
  EXPECT_TRUE(good) << error_of(good);
}

TEST(SurfaceStep, NonStepFileFailsCleanly) {
  TempDir dir;
  test::write_file(dir / "bad.step", "ISO-10303-21;\nHEADER;\nthis is not step\n");
  test::write_file(dir / "empty.stp", "");
  for (const char* name : {"bad.step", "empty.stp"}) {
    auto loaded = read_surface(dir / name);
    ASSERT_FALSE(loaded) << name;
    EXPECT_TRUE(loaded.error().code == ErrorCode::InvalidInput ||
                loaded.error().code == ErrorCode::NotFound)
        << loaded.error().message;
    EXPECT_NE(loaded.error().message.find(name), std::string::npos) << loaded.error().message;
  }
}

}  // namespace
}  // namespace hullform::io
