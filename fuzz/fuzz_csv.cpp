// libFuzzer harness: every trajectory and IMU file reader (dataset_io.h) on arbitrary bytes. A reader may reject
// the input with an exception (that is its contract for malformed files); anything else that goes wrong (a crash,
// a sanitizer report, a hang) is a finding.
#include <cstdint>
#include <stdexcept>

#include "fuzz_util.h"
#include "toa_imu_localization/common/dataset_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path = til::fuzz::writeInput("input.csv", data + 1, size - 1);
  try {
    switch (data[0] % 6) {
      case 0: til::readEurocImuCsv(path); break;
      case 1: til::readEurocGroundTruthCsv(path); break;
      case 2: til::readTum(path); break;
      case 3: til::readTrajectory(path); break;
      case 4: til::readImuBiasCsv(path); break;
      case 5: til::detectTrajectoryFormat(path); break;
    }
  } catch (const std::exception&) {
    // A clear error for a malformed file: the expected outcome.
  }
  return 0;
}
