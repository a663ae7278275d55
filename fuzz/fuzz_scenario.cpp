// libFuzzer harness: the radio scenario loader (radio/toa_config.h) and the deployment loader (common/deployment.h)
// on arbitrary bytes, in memory (their stream overloads, the code the file loaders run).
// A malformed file must give an exception naming what is wrong; a crash, a sanitizer report or a hang is a finding.
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>

#include "toa_imu_localization/common/deployment.h"
#include "toa_imu_localization/radio/toa_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::istringstream in(std::string(reinterpret_cast<const char*>(data + 1), size - 1));
  try {
    if (data[0] % 2 == 0) til::radio::loadScenario(in, "input.yaml");
    else til::loadDeployment(in, "input.yaml");
  } catch (const std::exception&) {
  }
  return 0;
}
