// The JSON layer: the evaluation record's key set (an interface users script: scripts/evaluate, offline_run's
// metrics.json, results.json), null for missing values, exact round trip of doubles, and errors naming the file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/eval/report.h"

using namespace til;

namespace {

Trajectory straight(double offset_m, int n = 50) {
  Trajectory tr;
  for (int k = 0; k < n; ++k) {
    StampedPose p;
    p.t_s = 10.0 + 0.1 * k;
    p.p_body_in_world = Vec3(0.2 * k + offset_m, 0.0, 1.0);
    p.q_world_body = Quat::Identity();
    tr.push_back(p);
  }
  return tr;
}

std::set<std::string> keys(const Json& j) {
  std::set<std::string> out;
  for (const auto& kv : j.items()) out.insert(kv.key());
  return out;
}

std::string tmpPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("til_json_io_" + std::to_string(::getpid()) + "_" + name)).string();
}

}  // namespace

TEST(JsonIo, EvaluationRecordKeySetIsPinned) {
  const auto rep = eval::evaluateTrajectory(straight(0.3), straight(0.0));
  const Json j = eval::evaluationRecord(rep);
  const std::set<std::string> want = {"ate_m", "rmse_xyz_m", "mean_m", "median_m", "max_m", "horizontal_error_m",
                                      "vertical_error_m", "rot_rmse_deg", "rot_rmse_roll_pitch_deg", "rot_rmse_yaw_deg", "rot_max_deg",
                                      "rpe_consecutive", "rpe_1s", "count", "est_poses", "unmatched", "aligned",
                                      "association", "max_dt_s"};
  EXPECT_EQ(keys(j), want);
  EXPECT_EQ(keys(j["rpe_consecutive"]), (std::set<std::string>{"trans_m", "rot_deg", "count"}));
  EXPECT_EQ(keys(j["horizontal_error_m"]), (std::set<std::string>{"p50", "p80", "p90"}));
  // A constant 0.3 m offset along x: every error is exactly 0.3 (1e-12: sqrt of a mean of squares of 0.3).
  EXPECT_NEAR(j["ate_m"].get<double>(), 0.3, 1e-12);
  EXPECT_NEAR(j["rmse_xyz_m"][0].get<double>(), 0.3, 1e-12);
  EXPECT_EQ(j["count"].get<size_t>(), 50u);
  EXPECT_EQ(j["association"], "nearest");
  EXPECT_FALSE(j["aligned"].get<bool>());
  // The text scripts/evaluate prints is the same record.
  EXPECT_EQ(Json::parse(eval::toJson(rep)), j);
}

TEST(JsonIo, NoOrientationAndNaNGiveNull) {
  eval::EvaluationOptions o;
  o.rpe_delta_s = 100.0;  // longer than the 4.9 s trajectory: no RPE pair, NaN RMSEs
  const auto rep = eval::evaluateTrajectory(straight(0.1), straight(0.0), o);
  const Json j = eval::evaluationRecord(rep, /*has_orientation=*/false);
  EXPECT_TRUE(j.contains("rpe_100s"));
  EXPECT_TRUE(j["rpe_100s"]["trans_m"].is_null());
  EXPECT_EQ(j["rpe_100s"]["count"].get<size_t>(), 0u);
  for (const char* k : {"rot_rmse_deg", "rot_rmse_roll_pitch_deg", "rot_rmse_yaw_deg", "rot_max_deg"})
    EXPECT_TRUE(j[k].is_null()) << k;
  EXPECT_TRUE(j["rpe_consecutive"]["rot_deg"].is_null());
  EXPECT_FALSE(j["rpe_consecutive"]["trans_m"].is_null());
  EXPECT_TRUE(jsonNumber(NAN).is_null());
  EXPECT_TRUE(jsonNumber(INFINITY).is_null());
  EXPECT_EQ(jsonText(Json{{"x", NAN}}), "{\n  \"x\": null\n}\n");
}

TEST(JsonIo, RoundTripIsExactAndKeepsOrder) {
  const std::string path = tmpPath("rt/a.json");  // the parent folder is created
  Json j;
  j["zeta"] = 0.1 + 0.2;  // not representable in 17 digits of a naive printer: shortest round-trip text
  j["alpha"] = 1e-300;
  j["list"] = Json::array({1.0 / 3.0, -2.5e17});
  writeJsonFile(path, j);
  const Json r = readJsonFile(path);
  EXPECT_EQ(r["zeta"].get<double>(), 0.1 + 0.2);
  EXPECT_EQ(r["alpha"].get<double>(), 1e-300);
  EXPECT_EQ(r["list"][0].get<double>(), 1.0 / 3.0);
  EXPECT_EQ(r.begin().key(), "zeta");  // insertion order kept
  std::filesystem::remove_all(std::filesystem::path(path).parent_path());
}

TEST(JsonIo, ErrorsNameTheFile) {
  const std::string missing = tmpPath("missing.json");
  try {
    readJsonFile(missing);
    FAIL() << "no error for a missing file";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const std::string bad = tmpPath("bad.json");
  std::ofstream(bad) << "{\"per_update_ms\": [1.0, 2.0,";
  try {
    readJsonFile(bad);
    FAIL() << "no error for truncated JSON";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(bad + ": not valid JSON"), std::string::npos) << e.what();
  }
  std::filesystem::remove(bad);
  const std::string blocked = bad + ".dir";
  std::ofstream(blocked) << "x";  // a file where a folder is needed
  EXPECT_THROW(writeJsonFile(blocked + "/out.json", Json::object()), DatasetError);
  std::filesystem::remove(blocked);
}
