// libFuzzer harness: the radio scenario loader (radio/toa_config.h) and the deployment-file loader
// (common/deployment.h) on arbitrary bytes.
// A malformed file must give an exception naming what is wrong; a crash, a sanitizer report or a hang is a finding.
#include <cstdint>
#include <stdexcept>

#include "fuzz_util.h"
#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/radio/toa_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path = til::fuzz::writeInput("input.yaml", data + 1, size - 1);
  try {
    if (data[0] % 2 == 0) til::radio::loadScenarioFile(path);
    else til::loadDeployment(path);
  } catch (const std::exception&) {
  }
  return 0;
}
