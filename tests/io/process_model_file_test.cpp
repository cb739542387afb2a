// Process-model YAML: exact round trips, defaults for absent constants, atomic writes, and
// FILE:LINE:COL errors.

#include "hullform/io/process_model_file.hpp"

#include <gtest/gtest.h>

#include <string>

#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using forming::ProcessConstants;
using test::error_of;
using test::TempDir;

ProcessConstants calibrated() {
  ProcessConstants c;
  c.efficiency = 0.55;
  c.angle_coefficient = 0.3 * 1.1737230000000001;
  c.shrink_coefficient = 1.0 / 3.0;
  c.longitudinal_shrink_kn_per_j_mm = 0.125;
  c.thermal_diffusivity_mm2_s = 7.5;
  c.coil_length_mm = 60.0;
  c.expansion_per_heat_mm3_j = 2.7e-3;
  c.youngs_modulus_mpa = 205000.0;
  c.calibration_rounds = 4;
  return c;
}

void expect_same(const ProcessConstants& a, const ProcessConstants& b) {
  EXPECT_EQ(a.efficiency, b.efficiency);
  EXPECT_EQ(a.angle_coefficient, b.angle_coefficient);
  EXPECT_EQ(a.shrink_coefficient, b.shrink_coefficient);
  EXPECT_EQ(a.longitudinal_shrink_kn_per_j_mm, b.longitudinal_shrink_kn_per_j_mm);
  EXPECT_EQ(a.thermal_diffusivity_mm2_s, b.thermal_diffusivity_mm2_s);
  EXPECT_EQ(a.coil_length_mm, b.coil_length_mm);
  EXPECT_EQ(a.expansion_per_heat_mm3_j, b.expansion_per_heat_mm3_j);
  EXPECT_EQ(a.youngs_modulus_mpa, b.youngs_modulus_mpa);
  EXPECT_EQ(a.calibration_rounds, b.calibration_rounds);
}

TEST(ProcessModelFile, RoundTripsExactly) {
  for (const ProcessConstants& c : {ProcessConstants{}, calibrated()}) {
    const std::string text = process_model_to_yaml(c);
    auto back = parse_process_model_yaml(text, "model.yaml");
    ASSERT_TRUE(back) << error_of(back) << "\n" << text;
    expect_same(c, *back);
  }
}

TEST(ProcessModelFile, AbsentConstantsTakeTheDefaults) {
  auto c = parse_process_model_yaml("kind: process-model\nangle_coefficient: 0.37\n", "m.yaml");
  ASSERT_TRUE(c) << error_of(c);
  EXPECT_EQ(c->angle_coefficient, 0.37);
  const ProcessConstants defaults;
  EXPECT_EQ(c->shrink_coefficient, defaults.shrink_coefficient);
  EXPECT_EQ(c->efficiency, defaults.efficiency);
  EXPECT_EQ(c->calibration_rounds, 0);
}

TEST(ProcessModelFile, WritesAtomicallyAndRefusesInvalidConstants) {
  TempDir dir;
  const auto file = dir / "cell-1.yaml";
  ASSERT_TRUE(write_process_model(calibrated(), file));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"cell-1.yaml"});
  auto back = read_process_model(file);
  ASSERT_TRUE(back) << error_of(back);
  expect_same(calibrated(), *back);
  ProcessConstants bad = calibrated();
  bad.angle_coefficient = -1.0;
  auto refused = write_process_model(bad, file);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::InvalidConfig);
  EXPECT_NE(refused.error().message.find("angle_coefficient"), std::string::npos);
  back = read_process_model(file);  // the old file is untouched
  ASSERT_TRUE(back);
  expect_same(calibrated(), *back);
  EXPECT_EQ(read_process_model(dir / "none.yaml").error().code, ErrorCode::NotFound);
}

TEST(ProcessModelFile, ErrorsNameFileLineAndColumn) {
  struct Case {
    const char* text;
    const char* message;
    ErrorCode code;
  };
  const Case cases[] = {
      {"kind: process-model\nangle_coefficent: 0.3\n", "m.yaml:2:1: unknown key 'angle_coefficent'",
       ErrorCode::InvalidInput},
      {"kind: process-model\nefficiency: 0.5\nefficiency: 0.6\n",
       "m.yaml:3:1: duplicate key 'efficiency'", ErrorCode::InvalidInput},
      {"kind: surface\n", "m.yaml:1:7: kind 'surface' is not supported", ErrorCode::Unsupported},
      {"efficiency: 0.5\n", "m.yaml:1:1: missing key 'kind'", ErrorCode::InvalidInput},
      {"kind: process-model\nshrink_coefficient: -0.3\n",
       "m.yaml:2:21: expected shrink_coefficient to be positive", ErrorCode::InvalidInput},
      {"kind: process-model\ncoil_length_mm: .inf\n",
       "m.yaml:2:17: expected coil_length_mm: a finite number", ErrorCode::InvalidInput},
      {"kind: process-model\nefficiency: 1.5\n", "m.yaml:2:13: expected efficiency at most 1",
       ErrorCode::InvalidInput},
      {"kind: process-model\ncalibration_rounds: 2.5\n",
       "m.yaml:2:21: expected calibration_rounds: a non-negative integer", ErrorCode::InvalidInput},
      {"kind: process-model\nangle_coefficient: [0.3]\n",
       "m.yaml:2:20: expected angle_coefficient: a positive number", ErrorCode::InvalidInput},
      {"kind: [process-model\n", "m.yaml:", ErrorCode::InvalidInput},
      {"", "m.yaml:1:1: expected a mapping", ErrorCode::InvalidInput},
      {"kind: process-model\n---\nkind: process-model\n", "m.yaml:2:1: expected one YAML document",
       ErrorCode::InvalidInput},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    auto parsed = parse_process_model_yaml(c.text, "m.yaml");
    ASSERT_FALSE(parsed);
    EXPECT_EQ(parsed.error().code, c.code);
    EXPECT_EQ(parsed.error().message.rfind(c.message, 0), 0u) << parsed.error().message;
  }
}

}  // namespace
}  // namespace hullform::io
