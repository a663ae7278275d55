// libFuzzer harness: every trajectory, IMU and UTIL UWB file reader (dataset_io.h) on arbitrary bytes. A reader may reject
// the input with an exception (that is its contract for malformed files); anything else that goes wrong (a crash,
// a sanitizer report, a hang) is a finding.
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

#include "fuzz_util.h"
#include "toa_imu_localization/io/dataset_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path = til::fuzz::writeInput("input.csv", data + 1, size - 1);
  try {
    switch (data[0] % 10) {
      case 0: til::readEurocImuCsv(path); break;
      case 1: til::readEurocGroundTruthCsv(path); break;
      case 2: til::readTum(path); break;
      case 3: til::readTrajectory(path); break;
      case 4: til::readImuBiasCsv(path); break;
      case 5: til::detectTrajectoryFormat(path); break;
      case 6: til::readUtilAnchorsCsv(path); break;
      default: {
        // A UTIL UWB folder whose imu.csv, gt_pose.csv, twr.csv or tdoa.csv is the input, the others valid.
        static const char* kFiles[4] = {"imu.csv", "gt_pose.csv", "twr.csv", "tdoa.csv"};
        const std::string dir = til::fuzz::scratchDir() + "/util";
        if (std::system(("mkdir -p '" + dir + "'").c_str()) != 0) std::abort();
        const std::string valid[4] = {"t_s,ax,ay,az,gx,gy,gz\n0.0,0,0,9.81,0,0,0\n0.001,0,0,9.81,0,0,0\n",
                                      "t_s,x,y,z,qx,qy,qz,qw\n0.0,0,0,0,0,0,0,1\n0.005,0,0,0,0,0,0,1\n",
                                      "t_s,anchor_id,range_m\n0.002,0,1.5\n", "t_s,idA,idB,tdoa_m\n0.002,0,1,0.5\n"};
        const int which = data[0] % 10 - 7 + (data[0] / 10) % 2;  // 0..3
        for (int i = 0; i < 4; ++i) {
          std::ofstream f(dir + "/" + kFiles[i], std::ios::binary | std::ios::trunc);
          if (i == which) f.write(reinterpret_cast<const char*>(data + 1), std::streamsize(size - 1));
          else f << valid[i];
        }
        std::ofstream(dir + "/anchors.csv") << "anchor_id,x,y,z\n0,0,0,0\n1,1,0,0\n";
        til::loadUtilUwb(dir);
        break;
      }
    }
  } catch (const std::exception&) {
    // A clear error for a malformed file: the expected outcome.
  }
  return 0;
}
