// libFuzzer harness: every trajectory, IMU and UTIL UWB file reader (dataset_io.h) on arbitrary bytes, in memory
// (the readers' TextInput / TextOpener overloads, the code the file readers run). A reader may reject the input
// with an exception (that is its contract for malformed files); anything else that goes wrong (a crash, a
// sanitizer report, a hang) is a finding.
#include <cstdint>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "toa_imu_localization/io/dataset_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  std::istringstream in(text);
  const til::TextInput src{in, "input.csv"};
  try {
    switch (data[0] % 10) {
      case 0: til::readEurocImuCsv(src); break;
      case 1: til::readEurocGroundTruthCsv(src); break;
      case 2: til::readTum(src); break;
      case 3: til::readTrajectory(src); break;
      case 4: til::readImuBiasCsv(src); break;
      case 5: til::detectTrajectoryFormat(src); break;
      case 6: til::readUtilAnchorsCsv(src); break;
      default: {
        // A UTIL UWB folder whose imu.csv, gt_pose.csv, twr.csv, tdoa.csv or tof.csv is the input, the others valid.
        std::map<std::string, std::string> files = {
            {"imu.csv", "t_s,ax,ay,az,gx,gy,gz\n0.0,0,0,9.81,0,0,0\n0.001,0,0,9.81,0,0,0\n"},
            {"gt_pose.csv", "t_s,x,y,z,qx,qy,qz,qw\n0.0,0,0,0,0,0,0,1\n0.005,0,0,0,0,0,0,1\n"},
            {"twr.csv", "t_s,anchor_id,range_m\n0.002,0,1.5\n"},
            {"tdoa.csv", "t_s,idA,idB,tdoa_m\n0.002,0,1,0.5\n"},
            {"tof.csv", "t_s,range_m\n0.003,1.2\n"},
            {"anchors.csv", "anchor_id,x,y,z\n0,0,0,0\n1,1,0,0\n"}};
        static const char* kInput[5] = {"imu.csv", "gt_pose.csv", "twr.csv", "tdoa.csv", "tof.csv"};
        files[kInput[(data[0] / 10) % 5]] = text;
        const til::TextOpener open = [&files](const std::string& name) -> std::unique_ptr<std::istream> {
          const auto it = files.find(name);
          if (it == files.end()) return nullptr;
          return std::make_unique<std::istringstream>(it->second);
        };
        til::readUtilUwb(open, "util");
        break;
      }
    }
  } catch (const std::exception&) {
    // A clear error for a malformed file: the expected outcome.
  }
  return 0;
}
