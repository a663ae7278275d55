// UTIL UWB folders (io/dataset_io.h loadUtilUwb): a synthetic folder in the dataset's layout, written here from
// the analytic test flight, read back (columns, anchor id mapping, TDOA convention, ground-truth latency); bad input
// (missing files, malformed and unsorted lines, unknown anchors); the bias and IMU-noise calibration
// (experiment/uwb_calibration.h); the one place a range bias is removed; TDOA only for estimators that model it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <iomanip>
#include <random>

#include "helpers/expect_error.h"
#include "helpers/sim_flight.h"
#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/common/input_checks.h"
#include "toa_imu_localization/eval/metrics.h"
#include "toa_imu_localization/experiment/offline_run.h"
#include "toa_imu_localization/experiment/uwb_calibration.h"

namespace fs = std::filesystem;
using namespace til;

using til::testing::expectErrorWith;

namespace {

// Anchors 0..4 of the synthetic folder (UTIL numbers them from 0), and their true range biases.
const std::vector<Vec3> kAnchors = {{-4, -4, 0.2}, {4, -4, 3.0}, {4, 4, 0.2}, {-4, 4, 3.0}, {0, 0, 3.2}};
const std::vector<double> kBias = {-0.25, -0.30, -0.20, -0.34, -0.28};
const Vec3 kLever(-0.01245, 0.00127, 0.0908);
constexpr double kLatency = 0.004;  // the folder's ground truth is stamped this much late
constexpr double kDuration = 4.0;

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::path(TIL_BINARY_DIR) / "test_tmp" / "util_uwb" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Vec3 antennaAt(double t) {
  const Pose3 p = til::testing::simPose(t);
  return p.p_body_in_world + p.R_world_body * kLever;
}

// A UTIL folder: IMU (file columns acc then gyro), ground truth stamped kLatency late, anchors with an orientation,
// TWR round robin at 80 Hz with the anchor's bias and noise sigma, TDOA of consecutive pairs.
fs::path writeFolder(const std::string& name, double sigma = 0.0, bool tdoa = true) {
  const fs::path d = tempDir(name);
  const auto f = til::testing::simulateFlight(kDuration, 0.0, Vec3::Zero(), Vec3::Zero(), 7);
  std::ofstream imu(d / "imu.csv"), gt(d / "gt_pose.csv"), an(d / "anchors.csv"), twr(d / "twr.csv");
  imu << std::setprecision(10) << "t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,gyro_y_radps,gyro_z_radps\n";
  gt << std::setprecision(10) << "t_s,x_m,y_m,z_m,qx,qy,qz,qw\n";
  for (size_t i = 0; i < f.imu.size(); ++i) {
    const auto& s = f.imu[i];
    imu << s.t_s << "," << s.acc_mps2.x() << "," << s.acc_mps2.y() << "," << s.acc_mps2.z() << "," << s.gyro_radps.x()
        << "," << s.gyro_radps.y() << "," << s.gyro_radps.z() << "\n";
    const auto& p = f.truth[i];
    const Quat& q = p.q_world_body;
    gt << p.t_s + kLatency << "," << p.p_body_in_world.x() << "," << p.p_body_in_world.y() << ","
       << p.p_body_in_world.z() << "," << q.x() << "," << q.y() << "," << q.z() << "," << q.w() << "\n";
  }
  an << "anchor_id,x_m,y_m,z_m,qw,qx,qy,qz\n";
  for (size_t a = 0; a < kAnchors.size(); ++a)
    an << a << "," << kAnchors[a].x() << "," << kAnchors[a].y() << "," << kAnchors[a].z() << ",1,0,0,0\n";
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 1.0);
  twr << std::setprecision(10) << "t_s,anchor_id,range_m\n";
  for (int k = 0; k * 0.0125 < kDuration - 0.01; ++k) {
    const double t = 0.003 + k * 0.0125;
    const size_t a = size_t(k) % kAnchors.size();
    twr << t << "," << a << "," << (antennaAt(t) - kAnchors[a]).norm() + kBias[a] + sigma * N(rng) << "\n";
  }
  if (tdoa) {
    std::ofstream td(d / "tdoa.csv");
    td << std::setprecision(10) << "t_s,idA,idB,tdoa_m\n";
    for (int k = 0; k * 0.01 < kDuration - 0.01; ++k) {
      const double t = 0.001 + k * 0.01;
      const size_t a = size_t(k) % kAnchors.size(), b = (a + 1) % kAnchors.size();
      td << t << "," << a << "," << b << "," << (antennaAt(t) - kAnchors[b]).norm() - (antennaAt(t) - kAnchors[a]).norm()
         << "\n";
    }
  }
  return d;
}

// Replaces line `line` (1-based) of a file.
void setLine(const fs::path& p, size_t line, const std::string& text) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  in.close();
  lines.at(line - 1) = text;
  std::ofstream out(p);
  for (const auto& l : lines) out << l << "\n";
}

}  // namespace

// readUtilUwb on files from an opener (in memory) reads what loadUtilUwb reads from the folder, and an absent file
// is named as in a folder.
TEST(UtilUwb, ReadFromAnOpenerAsFromTheFolder) {
  const fs::path d = writeFolder("opener");
  std::map<std::string, std::string> files;
  for (const auto& e : fs::directory_iterator(d)) {
    std::ifstream f(e.path());
    files[e.path().filename().string()] = std::string(std::istreambuf_iterator<char>(f), {});
  }
  const TextOpener open = [&files](const std::string& name) -> std::unique_ptr<std::istream> {
    const auto it = files.find(name);
    return it == files.end() ? nullptr : std::make_unique<std::istringstream>(it->second);
  };
  const UtilUwbDataset a = loadUtilUwb(d.string()), b = readUtilUwb(open, d.string());
  ASSERT_EQ(a.data.imu.size(), b.data.imu.size());
  ASSERT_EQ(a.twr.size() + a.tdoa.size(), b.twr.size() + b.tdoa.size());
  ASSERT_GT(a.data.imu.size(), 100u);
  EXPECT_EQ(a.data.imu.back().acc_mps2, b.data.imu.back().acc_mps2);
  EXPECT_EQ(a.data.groundtruth.size(), b.data.groundtruth.size());
  EXPECT_EQ(a.twr_path, b.twr_path);
  files.erase("imu.csv");
  expectErrorWith<DatasetError>([&] { readUtilUwb(open, d.string()); }, {(d / "imu.csv").string(), "missing"});
}

TEST(UtilUwb, DetectedAndReadBack) {
  const fs::path d = writeFolder("read");
  EXPECT_TRUE(isUtilUwbFolder(d.string()));
  EXPECT_EQ(findDataset(d.string()).layout, DatasetLayout::kUtilUwb);
  const UtilUwbDataset u = loadUtilUwb(d.string());
  const auto f = til::testing::simulateFlight(kDuration, 0.0, Vec3::Zero(), Vec3::Zero(), 7);
  ASSERT_EQ(u.data.imu.size(), f.imu.size());
  // Columns: the file has acc before gyro; 10 significant digits printed.
  EXPECT_NEAR((u.data.imu[17].gyro_radps - f.imu[17].gyro_radps).norm(), 0.0, 1e-8);
  EXPECT_NEAR((u.data.imu[17].acc_mps2 - f.imu[17].acc_mps2).norm(), 0.0, 1e-7);
  // Ground truth: scalar-last quaternion, stamps minus the 4 ms latency (so they equal the IMU's again).
  ASSERT_EQ(u.data.groundtruth.size(), f.truth.size());
  EXPECT_NEAR(u.data.groundtruth[40].t_s, f.truth[40].t_s, 1e-9);
  EXPECT_NEAR(u.data.groundtruth[40].q_world_body.angularDistance(f.truth[40].q_world_body), 0.0, 1e-7);
  // loadDataset gives the same IMU and ground truth.
  const Dataset ds = loadDataset(d.string());
  EXPECT_EQ(ds.imu.size(), u.data.imu.size());
  EXPECT_DOUBLE_EQ(ds.groundtruth[40].t_s, u.data.groundtruth[40].t_s);
  // Anchors: station id = anchor id + 1, positions kept, a valid deployment.
  ASSERT_EQ(u.anchors.size(), kAnchors.size());
  for (size_t a = 0; a < kAnchors.size(); ++a) {
    EXPECT_EQ(u.anchors[a].bs.id, int(a) + 1);
    EXPECT_NEAR((u.anchors[a].bs.p_in_world - kAnchors[a]).norm(), 0.0, 1e-12);
  }
  EXPECT_TRUE(stationProblems(u.anchors, kMaxPrsCombSize, [](size_t) { return std::string(); }).empty());
  // TWR: kToa, bs_id = anchor + 1, the reader's sigma.
  ASSERT_GT(u.twr.size(), 300u);
  EXPECT_EQ(u.twr[1].type, MeasurementType::kToa);
  EXPECT_EQ(u.twr[1].bs_id, 2);
  EXPECT_EQ(u.twr[1].ref_bs_id, 0);
  EXPECT_DOUBLE_EQ(u.twr[1].sigma_m, UtilUwbOptions{}.range_sigma_m);
  EXPECT_NEAR(u.twr[1].range_m, (antennaAt(u.twr[1].t_s) - kAnchors[1]).norm() + kBias[1], 1e-8);
  // TDOA: bs_id = B + 1, ref_bs_id = A + 1, value d_B - d_A.
  ASSERT_GT(u.tdoa.size(), 300u);
  const auto& td = u.tdoa[3];  // pair 3 -> 4
  EXPECT_EQ(td.type, MeasurementType::kTdoa);
  EXPECT_EQ(td.ref_bs_id, 4);
  EXPECT_EQ(td.bs_id, 5);
  EXPECT_NEAR(td.range_m, (antennaAt(td.t_s) - kAnchors[4]).norm() - (antennaAt(td.t_s) - kAnchors[3]).norm(), 1e-8);
  EXPECT_TRUE(u.skipped.empty());
}

TEST(UtilUwb, MissingFiles) {
  const fs::path d = writeFolder("missing");
  // No ground truth: a user's own flight. The folder is still this layout; the ground truth is empty.
  fs::remove(d / "gt_pose.csv");
  EXPECT_TRUE(isUtilUwbFolder(d.string()));
  {
    const UtilUwbDataset u = loadUtilUwb(d.string());
    EXPECT_TRUE(u.data.groundtruth.empty());
    EXPECT_FALSE(u.data.imu.empty());
    EXPECT_FALSE(u.twr.empty());
  }
  fs::remove(d / "twr.csv");
  EXPECT_NO_THROW(loadUtilUwb(d.string()));  // TDOA alone is a UTIL folder
  fs::remove(d / "tdoa.csv");
  expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"twr.csv", "missing", "tdoa.csv"});
  fs::remove(d / "anchors.csv");
  EXPECT_FALSE(isUtilUwbFolder(d.string()));
  expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"anchors.csv", "missing"});
  expectErrorWith<DatasetError>([&] { findDataset(d.string()); }, {"no dataset found", "anchors.csv"});
}

TEST(UtilUwb, MalformedAndUnsortedLinesNameFileAndLine) {
  {
    const fs::path d = writeFolder("malformed");
    setLine(d / "twr.csv", 5, "0.05,1");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"twr.csv:5:", "expected 3 fields"});
  }
  {
    const fs::path d = writeFolder("badnumber");
    setLine(d / "imu.csv", 9, "0.04,1,2,x,4,5,6");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"imu.csv:9:", "'x'"});
  }
  {
    const fs::path d = writeFolder("badanchor");
    setLine(d / "twr.csv", 4, "0.03,-1,2.0");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"twr.csv:4:", "anchor id '-1'"});
  }
  {
    const fs::path d = writeFolder("unsorted");
    setLine(d / "gt_pose.csv", 6, "0.0001,0,0,0,0,0,0,1");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"gt_pose.csv:6:", "not sorted"});
  }
  {
    const fs::path d = writeFolder("unsorted_tdoa");
    setLine(d / "tdoa.csv", 10, "0.0,1,2,0.5");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"tdoa.csv:10:", "not sorted"});
  }
  {
    const fs::path d = writeFolder("dup_anchor");
    setLine(d / "anchors.csv", 3, "0,1,2,3,1,0,0,0");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"anchors.csv:3:", "anchor 0 listed twice"});
  }
  {
    const fs::path d = writeFolder("bad_quat");
    setLine(d / "gt_pose.csv", 3, "0.009,0,0,0,0,0,0,0");
    expectErrorWith<DatasetError>([&] { loadUtilUwb(d.string()); }, {"gt_pose.csv:3:", "quaternion"});
  }
}

TEST(UtilUwb, UnknownAnchorRowsAreCountedAndDropped) {
  const fs::path d = writeFolder("unknown");
  setLine(d / "twr.csv", 2, "0.003,9,3.0");
  setLine(d / "twr.csv", 3, "0.0155,9,3.0");
  setLine(d / "tdoa.csv", 2, "0.001,0,11,0.5");
  const size_t rows_twr = loadUtilUwb(writeFolder("known").string()).twr.size();
  const UtilUwbDataset u = loadUtilUwb(d.string());
  EXPECT_EQ(u.twr.size(), rows_twr - 2);
  EXPECT_EQ(u.skipped.at("twr_unknown_anchor"), 2u);
  EXPECT_EQ(u.skipped.at("tdoa_unknown_anchor"), 1u);
  ASSERT_EQ(u.warnings.size(), 3u);
  EXPECT_NE(u.warnings[0].find("twr.csv:2:"), std::string::npos) << u.warnings[0];
  EXPECT_NE(u.warnings[0].find("anchor 9"), std::string::npos) << u.warnings[0];
}

TEST(UtilUwb, BiasCalibrationRecoversTheBiasesAndRoundTripsAsDeployment) {
  const UtilUwbDataset u = loadUtilUwb(writeFolder("calib", 0.03, false).string());
  const auto stats = pipeline::rangeBiasStats(u.twr, u.data.groundtruth, u.anchors, kLever);
  ASSERT_EQ(stats.size(), kAnchors.size());
  for (size_t a = 0; a < kAnchors.size(); ++a) {
    const auto& s = stats.at(int(a) + 1);
    // ~64 ranges per anchor with sigma 3 cm: the median's std is about 1.25 * 0.03 / 8 = 5 mm; 2 cm is 4 of those.
    EXPECT_NEAR(s.median_m, kBias[a], 0.02) << "anchor " << a;
    EXPECT_NEAR(s.robust_std_m, 0.03, 0.012) << "anchor " << a;
    EXPECT_EQ(s.outliers, 0u);
  }
  // Without the lever arm the z offset of 9 cm shows up in the errors: the calibration does use it.
  const auto no_lever = pipeline::rangeBiasStats(u.twr, u.data.groundtruth, u.anchors, Vec3::Zero());
  double diff = 0;
  for (const auto& kv : no_lever) diff = std::max(diff, std::abs(kv.second.median_m - stats.at(kv.first).median_m));
  EXPECT_GT(diff, 0.03);
  // A station without ranges: filled or left out.
  auto partial = stats;
  partial.erase(3);
  const auto filled = pipeline::withRangeBiases(u.anchors, partial, -0.5);
  EXPECT_DOUBLE_EQ(*filled[2].range_bias_m, -0.5);
  EXPECT_FALSE(pipeline::withRangeBiases(u.anchors, partial, std::nullopt)[2].range_bias_m.has_value());
  // The deployment file written reads back with the same biases (9 decimals).
  const fs::path y = tempDir("calib_yaml") / "anchors_bias.yaml";
  writeDeployment(y.string(), filled, {"test"});
  const auto back = loadDeployment(y.string());
  ASSERT_EQ(back.size(), filled.size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_EQ(back[i].bs.id, filled[i].bs.id);
    EXPECT_NEAR((back[i].bs.p_in_world - filled[i].bs.p_in_world).norm(), 0.0, 1e-9);
    ASSERT_TRUE(back[i].range_bias_m.has_value());
    EXPECT_NEAR(*back[i].range_bias_m, *filled[i].range_bias_m, 1e-9);
  }
}

TEST(UtilUwb, RangeBiasIsRemovedFromToaOnly) {
  std::vector<StationConfig> st(2);
  st[0].bs.id = 1;
  st[0].range_bias_m = -0.25;
  st[1].bs.id = 2;
  const auto bias = rangeBiasesOf(st);
  ASSERT_EQ(bias.size(), 1u);
  RangeMeasurement r;
  r.bs_id = 1;
  r.range_m = 3.0;
  EXPECT_TRUE(removeRangeBias(bias, &r));
  EXPECT_DOUBLE_EQ(r.range_m, 3.25);  // measured = true + bias
  RangeMeasurement other = r;
  other.bs_id = 2;
  EXPECT_FALSE(removeRangeBias(bias, &other));
  RangeMeasurement td = r;
  td.type = MeasurementType::kTdoa;
  td.ref_bs_id = 2;
  EXPECT_FALSE(removeRangeBias(bias, &td));
  EXPECT_DOUBLE_EQ(td.range_m, 3.25);
  // The offline runs hand the stations' biases to the input sequencer.
  pipeline::OfflineOptions opt;
  opt.stations = st;
  EXPECT_EQ(pipeline::sequencerParamsFor(opt).range_bias_m, bias);
  pipeline::SequencerParams bad;
  bad.range_bias_m[3] = NAN;
  EXPECT_FALSE(bad.validate().empty());
}

TEST(UtilUwb, TdoaReachesOnlyEstimatorsThatModelIt) {
  // A UTIL TDOA row (bs_id = B, ref_bs_id = A) passes the input checks of an estimator that models range
  // differences, and is refused (counted under its reason) by one that does not: never used as a range.
  const std::map<int, Vec3> stations = {{1, Vec3::Zero()}, {2, Vec3::Ones()}};
  RangeCheck c;
  c.stations = &stations;
  c.have_imu = c.initialized = true;
  RangeMeasurement r;
  r.t_s = 0.0;
  r.bs_id = 2;
  r.range_m = 0.5;
  r.type = MeasurementType::kTdoa;
  r.ref_bs_id = 1;
  std::string detail;
  double k = -1;
  c.accepted_types = measurementTypeBit(MeasurementType::kToa) | measurementTypeBit(MeasurementType::kTdoa);
  EXPECT_EQ(rangeRejection(r, c, &detail, &k), nullptr) << detail;
  c.accepted_types = measurementTypeBit(MeasurementType::kToa);
  const char* why = rangeRejection(r, c, &detail, &k);
  ASSERT_NE(why, nullptr);
  EXPECT_STREQ(why, "range_type_unsupported");
}

TEST(UtilUwb, ImuWhiteNoiseDensities) {
  // White noise of known densities at 1 kHz plus constant biases and a slow drift (which the differences remove).
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0.0, 1.0);
  const double dt = 0.001, ng = 3e-4, na = 2e-3;
  std::vector<ImuSample> imu;
  for (int k = 0; k < 60000; ++k) {
    ImuSample s;
    s.t_s = k * dt;
    s.gyro_radps = Vec3(0.01, -0.02, 0.003) + ng / std::sqrt(dt) * Vec3(N(rng), N(rng), N(rng));
    s.acc_mps2 = Vec3(0.1, 0.2, 9.81 + 1e-3 * s.t_s) + na / std::sqrt(dt) * Vec3(N(rng), N(rng), N(rng));
    imu.push_back(s);
  }
  const auto w = pipeline::imuWhiteNoise(imu);
  EXPECT_NEAR(w.rate_hz, 1000.0, 1e-6);
  for (int i = 0; i < 3; ++i) {
    // 60000 samples: the std estimate's relative error is about 1 / sqrt(2 * 60000) = 0.3 %; 2 % is > 6 of those.
    EXPECT_NEAR(w.gyro_density[i], ng, 0.02 * ng);
    EXPECT_NEAR(w.acc_density[i], na, 0.02 * na);
    // Allan deviation at 1 s of white noise is N / sqrt(1 s); 59 clusters: ~10 % spread, 35 % allowed.
    EXPECT_NEAR(w.gyro_allan_1s[i], ng, 0.35 * ng);
  }
  EXPECT_THROW(pipeline::imuWhiteNoise(std::vector<ImuSample>(10)), std::invalid_argument);
}

TEST(UtilUwb, AirborneSpanFromGroundTruth) {
  Trajectory gt;
  for (int k = 0; k <= 2000; ++k) {
    StampedPose p;
    p.t_s = k * 0.005;  // 10 s
    const double t = p.t_s;
    // On the floor at 0.02 m, climbs from t = 3 s at 0.5 m/s to 1 m, lands again from t = 7 s.
    const double h = t < 3 ? 0.0 : t < 5 ? 0.5 * (t - 3) : t < 7 ? 1.0 : t < 9 ? 1.0 - 0.5 * (t - 7) : 0.0;
    p.p_body_in_world = Vec3(1, 2, 0.02 + h);
    gt.push_back(p);
  }
  const auto span = eval::airborneSpan(gt, 0.1);
  ASSERT_TRUE(span.has_value());
  EXPECT_NEAR(span->first, 3.2, 0.006);   // 0.1 m above the floor at 0.5 m/s, on the 5 ms grid
  EXPECT_NEAR(span->second, 8.8, 0.006);
  size_t above = 0;
  for (const auto& p : gt) above += p.p_body_in_world.z() > 0.12;
  EXPECT_EQ(eval::within(gt, span->first, span->second).size(), above);  // one climb, one descent: no dip between
  for (auto& p : gt) p.p_body_in_world.z() = 0.02;
  EXPECT_FALSE(eval::airborneSpan(gt, 0.1).has_value());
}
