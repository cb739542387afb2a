// Heating-job JSON: exact round trips, the documented field names, atomic writes, and one
// precise error per kind of bad input.

#include "hullform/io/job_file.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <numbers>
#include <string>

#include "io_test_support.hpp"

namespace hullform::io {
namespace {

using forming::HeatingJob;
using forming::HeatingPass;
using test::error_of;
using test::TempDir;

HeatingJob sample_job() {
  HeatingJob job;
  job.plate_id = "P-0042";
  job.thickness_mm = 29.0;
  job.cell_from_plate = Eigen::Translation3d(1234.5, -0.1, 1.0 / 3.0) *
                        Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, -0.4, 1.0).normalized());
  job.turn_over_after = true;
  job.prediction = {0.2, 0.0764, 0.618, 3, 94.25};
  for (int k = 0; k < 2; ++k) {
    HeatingPass p;
    p.index = k;
    p.kind = k == 0 ? forming::PassKind::Bending : forming::PassKind::Shrink;
    p.side = forming::PlateSide::Top;
    p.path_plate_mm = {{-1.0 / 7.0, -356.0, 0.1}, {0.0, 0.0, 1e-12}, {3.0, 356.0 + k, -0.2}};
    for (const auto& v : p.path_plate_mm) p.path_cell_mm.push_back(job.cell_from_plate * v);
    p.speed_mm_s = {10.4, 6.3 + k};
    p.power_kw = 90.0;
    p.predicted_angle_deg = 1.0000000000000002;
    p.predicted_shrink_mm = 0.147;
    p.spacing_mm = 125.0;
    p.capped = k == 1;
    job.passes.push_back(p);
  }
  return job;
}

bool bitwise_equal(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same(const HeatingJob& a, const HeatingJob& b) {
  EXPECT_EQ(a.plate_id, b.plate_id);
  EXPECT_TRUE(bitwise_equal(a.thickness_mm, b.thickness_mm));
  EXPECT_EQ(a.cell_from_plate.matrix(), b.cell_from_plate.matrix());
  EXPECT_EQ(a.turn_over_after, b.turn_over_after);
  EXPECT_EQ(a.prediction.other_face_passes, b.prediction.other_face_passes);
  EXPECT_TRUE(bitwise_equal(a.prediction.improvement, b.prediction.improvement));
  ASSERT_EQ(a.passes.size(), b.passes.size());
  for (std::size_t k = 0; k < a.passes.size(); ++k) {
    const HeatingPass& p = a.passes[k];
    const HeatingPass& q = b.passes[k];
    EXPECT_EQ(p.index, q.index);
    EXPECT_EQ(p.kind, q.kind);
    EXPECT_EQ(p.side, q.side);
    EXPECT_EQ(p.path_plate_mm, q.path_plate_mm);
    EXPECT_EQ(p.path_cell_mm, q.path_cell_mm);
    EXPECT_EQ(p.speed_mm_s, q.speed_mm_s);
    EXPECT_TRUE(bitwise_equal(p.power_kw, q.power_kw));
    EXPECT_TRUE(bitwise_equal(p.predicted_angle_deg, q.predicted_angle_deg));
    EXPECT_TRUE(bitwise_equal(p.spacing_mm, q.spacing_mm));
    EXPECT_EQ(p.capped, q.capped);
  }
}

TEST(JobFile, RoundTripsExactly) {
  const HeatingJob job = sample_job();
  auto back = parse_job_json(job_to_json_text(job), "job.json");
  ASSERT_TRUE(back) << error_of(back);
  expect_same(job, *back);
}

TEST(JobFile, WritesTheDocumentedFields) {
  const nlohmann::ordered_json j = job_to_json(sample_job());
  EXPECT_EQ(j["format"], "hullform-heating-job");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["plate_id"], "P-0042");
  EXPECT_EQ(j["thickness_mm"], 29.0);
  EXPECT_EQ(j["turn_over_after"], true);
  EXPECT_EQ(j["cell_from_plate"]["translation_mm"][0], 1234.5);
  EXPECT_EQ(j["cell_from_plate"]["rotation"].size(), 3u);
  EXPECT_EQ(j["prediction"]["other_face_passes"], 3);
  const auto& pass = j["passes"][1];
  EXPECT_EQ(pass["index"], 1);
  EXPECT_EQ(pass["kind"], "shrink");
  EXPECT_EQ(pass["side"], "top");
  EXPECT_EQ(pass["power_kw"], 90.0);
  EXPECT_EQ(pass["speed_mm_s"].size(), 2u);
  EXPECT_EQ(pass["path_plate_mm"].size(), 3u);
  EXPECT_EQ(pass["path_cell_mm"][2].size(), 3u);
  EXPECT_EQ(pass["capped"], true);
  EXPECT_NEAR(pass["length_mm"].get<double>(), sample_job().passes[1].length_mm(), 1e-12);
  EXPECT_NEAR(j["heating_time_s"].get<double>(), sample_job().heating_time_s(), 1e-12);
  // The documented order, which a person reading the file relies on.
  std::vector<std::string> keys;
  for (const auto& item : j.items()) keys.push_back(item.key());
  EXPECT_EQ(keys, (std::vector<std::string>{"format", "version", "plate_id", "thickness_mm",
                                            "cell_from_plate", "turn_over_after", "heating_time_s",
                                            "prediction", "passes"}));
}

TEST(JobFile, WritesAtomicallyAndReadsBack) {
  TempDir dir;
  const auto file = dir / "job.json";
  test::write_file(file, "old");
  ASSERT_TRUE(write_job_file(sample_job(), file));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"job.json"});
  auto back = read_job_file(file);
  ASSERT_TRUE(back) << error_of(back);
  expect_same(sample_job(), *back);
  auto missing = read_job_file(dir / "nothing.json");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::NotFound);
}

TEST(JobFile, IgnoresUnknownFieldsAndDefaultsOptionalOnes) {
  nlohmann::json j = nlohmann::json::parse(job_to_json_text(sample_job()));
  j["written_by"] = "a later version";
  j["passes"][0]["coil"] = "B";
  j.erase("prediction");
  j.erase("plate_id");
  j["passes"][0].erase("spacing_mm");
  j["passes"][0].erase("capped");
  auto job = job_from_json(j, "job.json");
  ASSERT_TRUE(job) << error_of(job);
  EXPECT_EQ(job->plate_id, "");
  EXPECT_EQ(job->prediction.improvement, 0.0);
  EXPECT_EQ(job->passes[0].spacing_mm, 0.0);
  EXPECT_FALSE(job->passes[0].capped);
}

struct BadCase {
  const char* what;
  void (*edit)(nlohmann::json&);
  const char* message;
  ErrorCode code;
};

TEST(JobFile, NamesTheFieldOfEachError) {
  const BadCase cases[] = {
      {"format", [](nlohmann::json& j) { j["format"] = "gcode"; },
       "job.json: format: expected \"hullform-heating-job\"", ErrorCode::Unsupported},
      {"version", [](nlohmann::json& j) { j["version"] = 2; },
       "job.json: version: version 2 is newer", ErrorCode::Unsupported},
      {"missing thickness", [](nlohmann::json& j) { j.erase("thickness_mm"); },
       "job.json: thickness_mm: missing", ErrorCode::InvalidInput},
      {"negative thickness", [](nlohmann::json& j) { j["thickness_mm"] = -1; },
       "job.json: thickness_mm: expected a positive number", ErrorCode::InvalidInput},
      {"rotation", [](nlohmann::json& j) { j["cell_from_plate"]["rotation"][0][0] = 2.0; },
       "job.json: cell_from_plate.rotation: expected a proper rotation", ErrorCode::InvalidInput},
      {"turn over", [](nlohmann::json& j) { j["turn_over_after"] = "yes"; },
       "job.json: turn_over_after: expected true or false", ErrorCode::InvalidInput},
      {"index", [](nlohmann::json& j) { j["passes"][1]["index"] = 5; },
       "job.json: passes[1].index: expected 1", ErrorCode::InvalidInput},
      {"kind", [](nlohmann::json& j) { j["passes"][0]["kind"] = "weld"; },
       "job.json: passes[0].kind: expected \"bending\" or \"shrink\"", ErrorCode::InvalidInput},
      {"speeds", [](nlohmann::json& j) { j["passes"][1]["speed_mm_s"].erase(1); },
       "job.json: passes[1].speed_mm_s: expected 2 speeds (one per segment), found 1",
       ErrorCode::InvalidInput},
      {"speed value", [](nlohmann::json& j) { j["passes"][0]["speed_mm_s"][1] = "fast"; },
       "job.json: passes[0].speed_mm_s[1]: expected a number, found a string",
       ErrorCode::InvalidInput},
      {"vertex",
       [](nlohmann::json& j) {
         j["passes"][0]["path_plate_mm"][2] = {1, 2};
       },
       "job.json: passes[0].path_plate_mm[2]: expected [x, y, z], found an array of 2",
       ErrorCode::InvalidInput},
      {"cell path", [](nlohmann::json& j) { j["passes"][1]["path_cell_mm"][1][2] = 99.0; },
       "job.json: passes[1].path_cell_mm[1]: differs from cell_from_plate applied to "
       "path_plate_mm[1]",
       ErrorCode::InvalidInput},
      {"power", [](nlohmann::json& j) { j["passes"][0]["power_kw"] = nullptr; },
       "job.json: passes[0].power_kw: expected a number, found null", ErrorCode::InvalidInput},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.what);
    nlohmann::json j = nlohmann::json::parse(job_to_json_text(sample_job()));
    c.edit(j);
    auto job = parse_job_json(j.dump(), "job.json");
    ASSERT_FALSE(job);
    EXPECT_EQ(job.error().code, c.code);
    EXPECT_EQ(job.error().message.rfind(c.message, 0), 0u) << job.error().message;
  }
}

TEST(JobFile, MalformedJsonNamesLineAndColumn) {
  auto job =
      parse_job_json("{\n  \"format\": \"hullform-heating-job\",\n  \"version\": ]\n}", "job.json");
  ASSERT_FALSE(job);
  EXPECT_EQ(job.error().code, ErrorCode::InvalidInput);
  EXPECT_EQ(job.error().message.rfind("job.json:3:14: expected valid JSON", 0), 0u)
      << job.error().message;
  EXPECT_FALSE(parse_job_json("", "empty.json"));
  EXPECT_FALSE(parse_job_json("[1, 2]", "list.json"));
}

}  // namespace
}  // namespace hullform::io
