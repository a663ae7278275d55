// Dataset readers/writers: the real EuRoC V1_01 files (row counts and first values from SOURCE.md), malformed lines,
// layout detection, and write/read round trips.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "helpers/expect_error.h"
#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/io/number_text.h"

namespace fs = std::filesystem;
using namespace til;

using til::testing::expectErrorWith;

namespace {

const std::string kEuroc = TIL_EUROC_DIR;

fs::path tempDir(const std::string& name) {
  const fs::path d = fs::path(TIL_BINARY_DIR) / "test_tmp" / "dataset_io" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string writeFile(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p.string();
}

}  // namespace

TEST(DatasetIo, NumbersAreWrittenAsPrintfWritesThem) {
  // The output files' numbers (io/number_text.h) are printf's "%.9f" and "%.17g", byte for byte: the files users
  // script stay the same. Values at the rounding edges, signed zeros, extremes, non-finite, and random ones.
  std::vector<double> v = {0.0, -0.0, 0.5e-9, 1.5e-9, 2.5e-9, -2.5e-9, 0.1, 1403715274.302142859, 1e-300, 1e300,
                           -1e300, std::numeric_limits<double>::max(), std::numeric_limits<double>::denorm_min(),
                           std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                           std::nan(""), 123456789.0000000005, 0.9999999995, 9.9999999995};
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 2000; ++i) v.push_back(u(rng) * std::pow(10.0, double(int(rng() % 40) - 20)));
  for (const double x : v) {
    char want[512];
    std::string got;
    std::snprintf(want, sizeof(want), "%.9f", x);
    til::io::appendFixed(got, x, 9);
    EXPECT_EQ(got, want) << "%.9f of " << x;
    got.clear();
    std::snprintf(want, sizeof(want), "%.17g", x);
    til::io::appendGeneral(got, x, 17);
    EXPECT_EQ(got, want) << "%.17g of " << x;
  }
  std::string i;
  til::io::appendInt(i, -1234567890123LL);
  EXPECT_EQ(i, "-1234567890123");
}

TEST(DatasetIo, RealImuMatchesSource) {
  std::vector<int64_t> ns;
  const auto imu = readEurocImuCsv(kEuroc + "/imu0.csv", &ns);
  ASSERT_EQ(imu.size(), 29120u);
  ASSERT_EQ(ns.size(), 29120u);
  EXPECT_EQ(ns.front(), 1403715273262142976LL);
  EXPECT_EQ(ns[9], 1403715273307142912LL);
  EXPECT_EQ(ns.back(), 1403715418857143040LL);
  // A double resolves 1.4e9 s to 2.4e-7 s: seconds are within 120 ns (half an ulp) of the exact stamp.
  EXPECT_LE(std::llabs(secondsToNs(imu[9].t_s) - ns[9]), 120);
  EXPECT_EQ(imu[9].t_s, nsToSeconds(ns[9]));
  // The file's text is a full-precision double; parsing must reproduce it exactly.
  EXPECT_EQ(imu[9].gyro_radps.z(), 0.07958701389094143);
  EXPECT_EQ(imu.front().acc_mps2.x(), 9.0874956666666655);
  // Strictly increasing at 200 Hz; 1 us covers the 5.000192 ms worst-case spacing and double rounding of 1.4e9 s.
  for (size_t k = 1; k < imu.size(); ++k) ASSERT_NEAR(imu[k].t_s - imu[k - 1].t_s, 0.005, 1e-6) << k;
}

TEST(DatasetIo, RealGroundTruthNsAndTumAgree) {
  std::vector<int64_t> stamps;
  const auto ns = readEurocGroundTruthCsv(kEuroc + "/groundtruth_ns.csv", &stamps);
  const auto tum = readTum(kEuroc + "/groundtruth.csv");
  ASSERT_EQ(ns.size(), 28712u);
  ASSERT_EQ(tum.size(), 28712u);
  EXPECT_EQ(stamps.front(), 1403715274302142976LL);
  EXPECT_EQ(stamps.back(), 1403715417857143040LL);
  EXPECT_EQ(ns.front().p_body_in_world, Vec3(0.878612, 2.142470, 0.947262));
  // Quaternions are renormalised on read; the file's 6 decimals make |q| differ from 1 by up to ~1e-6.
  const double kQuatTol = 2e-6;
  EXPECT_NEAR(ns.front().q_world_body.w(), 0.060514, kQuatTol);
  EXPECT_NEAR(ns.front().q_world_body.x(), -0.828459, kQuatTol);
  EXPECT_NEAR(ns.front().q_world_body.y(), -0.058956, kQuatTol);
  EXPECT_NEAR(ns.front().q_world_body.z(), -0.553641, kQuatTol);
  // TUM stamps are rounded to 10 us and snapped to IMU stamps by at most 3.34 us (SOURCE.md); 4 us bounds that.
  const double kSnapTol_s = 4e-6;
  for (size_t k = 0; k < ns.size(); k += 97) {
    ASSERT_NEAR(tum[k].t_s, ns[k].t_s, kSnapTol_s) << k;
    ASSERT_EQ(tum[k].p_body_in_world, ns[k].p_body_in_world) << k;  // same numeric strings, same doubles
    ASSERT_EQ(tum[k].q_world_body.coeffs(), ns[k].q_world_body.coeffs()) << k;  // xyzw vs wxyz order handled
  }
}

TEST(DatasetIo, LoadDatasetPrefersNsGroundTruth) {
  const Dataset ds = loadDataset(kEuroc);
  EXPECT_EQ(fs::path(ds.groundtruth_path).filename(), "groundtruth_ns.csv");
  EXPECT_EQ(ds.imu.size(), 29120u);
  EXPECT_EQ(ds.groundtruth.size(), 28712u);
}

TEST(DatasetIo, LoadFlatLayoutWithTumOnly) {
  const fs::path d = tempDir("flat_tum");
  fs::create_symlink(fs::path(kEuroc) / "imu0.csv", d / "imu0.csv");
  fs::create_symlink(fs::path(kEuroc) / "groundtruth.csv", d / "groundtruth.csv");
  const DatasetPaths p = findDataset(d.string());
  EXPECT_EQ(p.groundtruth_format, TrajectoryFormat::kTum);
  const Dataset ds = loadDataset(d.string());
  EXPECT_EQ(ds.groundtruth.size(), 28712u);
  EXPECT_NEAR(ds.groundtruth.front().t_s, 1403715274.30214, 1e-6);  // 1e-6: ulp of 1.4e9 s is 2.4e-7 s
}

TEST(DatasetIo, OfficialLayoutRoundTripIsExact) {
  Dataset ds = loadDataset(kEuroc);
  ds.imu.resize(500);
  ds.groundtruth.resize(500);
  ds.imu_stamps_ns.resize(500);
  ds.groundtruth_stamps_ns.resize(500);
  const fs::path d = tempDir("official");
  writeEurocFolder(d.string(), ds);
  for (const fs::path& dir : {d, d / "mav0"}) {  // DIR or DIR/mav0
    const Dataset back = loadDataset(dir.string());
    ASSERT_EQ(back.imu.size(), ds.imu.size());
    ASSERT_EQ(back.groundtruth.size(), ds.groundtruth.size());
    EXPECT_EQ(back.imu_stamps_ns, ds.imu_stamps_ns);  // exact ns survive the round trip
    EXPECT_EQ(back.groundtruth_stamps_ns, ds.groundtruth_stamps_ns);
    for (size_t k = 0; k < ds.imu.size(); ++k) {
      // Writers print the shortest text that reads back to the same double: exact equality is the contract.
      ASSERT_EQ(back.imu[k].t_s, ds.imu[k].t_s);
      ASSERT_EQ(back.imu[k].gyro_radps, ds.imu[k].gyro_radps);
      ASSERT_EQ(back.imu[k].acc_mps2, ds.imu[k].acc_mps2);
      ASSERT_EQ(back.groundtruth[k].t_s, ds.groundtruth[k].t_s);
      ASSERT_EQ(back.groundtruth[k].p_body_in_world, ds.groundtruth[k].p_body_in_world);
      // Re-normalising an already unit quaternion may move the last bit.
      ASSERT_TRUE(back.groundtruth[k].q_world_body.coeffs().isApprox(ds.groundtruth[k].q_world_body.coeffs(), 1e-15));
    }
  }
}

TEST(DatasetIo, TumRoundTripTo9Decimals) {
  Trajectory tr = readEurocGroundTruthCsv(kEuroc + "/groundtruth_ns.csv");
  tr.resize(300);
  const fs::path d = tempDir("tum");
  writeTum((d / "t.txt").string(), tr);
  EXPECT_EQ(detectTrajectoryFormat((d / "t.txt").string()), TrajectoryFormat::kTum);
  const Trajectory back = readTrajectory((d / "t.txt").string());
  ASSERT_EQ(back.size(), tr.size());
  for (size_t k = 0; k < tr.size(); ++k) {
    // %.9f of a 1.4e9 s stamp is finer than its 2.4e-7 s ulp, so the stamp itself comes back exactly.
    ASSERT_EQ(back[k].t_s, tr[k].t_s);
    // 9 decimals: half a unit in the 9th place, plus renormalisation of the quaternion.
    ASSERT_LT((back[k].p_body_in_world - tr[k].p_body_in_world).cwiseAbs().maxCoeff(), 6e-10);
    ASSERT_LT((back[k].q_world_body.coeffs() - tr[k].q_world_body.coeffs()).cwiseAbs().maxCoeff(), 2e-9);
  }
}

TEST(DatasetIo, StampConversionIsInverse) {
  for (int64_t ns : {0LL, 1LL, 999999999LL, 1000000000LL, 123456789012345LL, -1500000000LL})
    EXPECT_EQ(secondsToNs(nsToSeconds(ns)), ns) << ns;  // exact while 1 ns is above the ulp of the seconds
  // At 1.4e9 s a double resolves 2.4e-7 s, so a 1.4e18 ns stamp comes back within half an ulp (120 ns).
  EXPECT_LE(std::llabs(secondsToNs(nsToSeconds(1403715273262142976LL)) - 1403715273262142976LL), 120);
  EXPECT_EQ(secondsToNs(1.005), 1005000000LL);
  EXPECT_EQ(secondsToNs(-1.5), -1500000000LL);
  const auto imu = readEurocImuCsv(kEuroc + "/imu0.csv");
  for (const auto& s : imu) ASSERT_EQ(nsToSeconds(secondsToNs(s.t_s)), s.t_s);
}

TEST(DatasetIo, MalformedLinesNameFileAndLine) {
  const fs::path d = tempDir("malformed");
  const std::string hdr = "#timestamp [ns],wx,wy,wz,ax,ay,az\n";
  const std::string good = "1000,0.1,0.2,0.3,1,2,9.8\n";
  const std::string f1 = writeFile(d / "few.csv", hdr + good + "2000,0.1,0.2,0.3,1,2\n");
  expectErrorWith<DatasetError>([&] { readEurocImuCsv(f1); }, {f1 + ":3:", "expected 7 fields, found 6"});
  const std::string f2 = writeFile(d / "nan.csv", hdr + "1000,0.1,abc,0.3,1,2,9.8\n");
  expectErrorWith<DatasetError>([&] { readEurocImuCsv(f2); }, {f2 + ":2:", "'abc'"});
  const std::string f3 = writeFile(d / "stamp.csv", hdr + good + good + "\n1.5e9,0.1,0.2,0.3,1,2,9.8\n");
  expectErrorWith<DatasetError>([&] { readEurocImuCsv(f3); }, {f3 + ":5:", "integer"});
  const std::string f4 = writeFile(d / "empty_field.csv", hdr + "1000,0.1,,0.3,1,2,9.8\n");
  expectErrorWith<DatasetError>([&] { readEurocImuCsv(f4); }, {f4 + ":2:"});
  const std::string f5 = writeFile(d / "gt.csv", "#t,x,y,z,qw,qx,qy,qz\n1000,1,2,3,1,0,0\n");
  expectErrorWith<DatasetError>([&] { readEurocGroundTruthCsv(f5); }, {f5 + ":2:", "expected 8 or more fields"});
  const std::string f6 = writeFile(d / "tum.txt", "# t x y z qx qy qz qw\n1.0 1 2 3 0 0 0 1\n2.0 1 2 3 0 0 0 1 7\n");
  expectErrorWith<DatasetError>([&] { readTum(f6); }, {f6 + ":3:", "expected 8 fields, found 9"});
  const std::string f7 = writeFile(d / "zeroq.txt", "1.0 1 2 3 0 0 0 0\n");
  expectErrorWith<DatasetError>([&] { readTum(f7); }, {f7 + ":1:", "quaternion"});
  const std::string f8 = writeFile(d / "inf.txt", "1.0 1 2 inf 0 0 0 1\n");
  expectErrorWith<DatasetError>([&] { readTum(f8); }, {f8 + ":1:"});
}

TEST(DatasetIo, MissingInputsAreNamed) {
  const fs::path d = tempDir("missing");
  const std::string f = (d / "nope.csv").string();
  expectErrorWith<DatasetError>([&] { readEurocImuCsv(f); }, {f, "cannot open"});
  expectErrorWith<DatasetError>([&] { loadDataset(d.string()); }, {d.string(), "no dataset found"});
  expectErrorWith<DatasetError>([&] { loadDataset((d / "absent").string()); }, {"not a directory"});
  expectErrorWith<DatasetError>([&] { detectTrajectoryFormat(writeFile(d / "hdr.txt", "# only a header\n")); }, {"hdr.txt"});
  // Writing below a regular file cannot create the folder: the error names it.
  writeFile(d / "file", "x");
  expectErrorWith<DatasetError>([&] { writeTum((d / "file" / "t.txt").string(), {}); }, {(d / "file").string()});
}

TEST(DatasetIo, DetectsFormatByContent) {
  EXPECT_EQ(detectTrajectoryFormat(kEuroc + "/groundtruth.csv"), TrajectoryFormat::kTum);  // .csv but TUM inside
  EXPECT_EQ(detectTrajectoryFormat(kEuroc + "/groundtruth_ns.csv"), TrajectoryFormat::kEurocAsl);
  // The vicon2gt file has 17 columns; the reader keeps the pose and ignores the rest.
  const Trajectory v = readTrajectory(kEuroc + "/groundtruth_vicon2gt_20hz.csv");
  ASSERT_EQ(v.size(), 2895u);
  EXPECT_EQ(v.front().t_s, nsToSeconds(1403715273262142976LL));
  EXPECT_EQ(v.front().p_body_in_world, Vec3(0.878895, 2.1834, 0.948427));
}

// The file readers are their TextInput readers on the opened file: the same rows from text in memory, and the
// errors name what the caller called the text.
TEST(DatasetIo, TextInReadersGiveTheFileReadersRows) {
  const std::string path = kEuroc + "/groundtruth_ns.csv";
  std::ifstream f(path);
  const std::string text(std::istreambuf_iterator<char>(f), {});
  std::istringstream in(text), in2(text);
  std::vector<int64_t> ns_file, ns_text;
  const Trajectory a = readEurocGroundTruthCsv(path, &ns_file);
  const Trajectory b = readEurocGroundTruthCsv(TextInput{in, "memory"}, &ns_text);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(ns_file, ns_text);
  for (size_t i = 0; i < a.size(); i += 997) {
    EXPECT_EQ(a[i].t_s, b[i].t_s);
    EXPECT_EQ(a[i].p_body_in_world, b[i].p_body_in_world);
  }
  EXPECT_EQ(readTrajectory(TextInput{in2, "memory"}).size(), a.size());  // the format found in memory too
  std::istringstream bad("1.0 1 2 3 0 0 0 1\n2.0 1 2 x 0 0 0 1\n");
  expectErrorWith<DatasetError>([&] { readTum(TextInput{bad, "the message"}); }, {"the message:2:", "'x'"});
  std::istringstream none("# only a header\n");
  expectErrorWith<DatasetError>([&] { detectTrajectoryFormat(TextInput{none, "the message"}); }, {"the message"});
}

TEST(MeasurementType, NamesRoundTripAndUnknownIsRefused) {
  for (MeasurementType t : {MeasurementType::kToa, MeasurementType::kPseudorange, MeasurementType::kTdoa,
                            MeasurementType::kRtt}) {
    MeasurementType back = MeasurementType::kToa;
    ASSERT_TRUE(parseMeasurementType(measurementTypeName(t), &back)) << measurementTypeName(t);
    EXPECT_EQ(back, t);
  }
  MeasurementType unchanged = MeasurementType::kRtt;
  EXPECT_FALSE(parseMeasurementType("TOA", &unchanged));  // names are exact, lower case
  EXPECT_FALSE(parseMeasurementType("", &unchanged));
  EXPECT_EQ(unchanged, MeasurementType::kRtt);
}
