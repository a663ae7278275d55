// toa_generate: ground-truth trajectory -> simulated 5G NR TOA ranges (CSV) + per-BS error statistics compared
// with the paper's Table II (stdout and FILE.stats.json); optionally one epoch's correlation profile (Fig. 2).
// The work is experiment/toa_generate_tool.h. See --help.
#include <iostream>

#include "toa_imu_localization/experiment/toa_generate_tool.h"

int main(int argc, char** argv) {
  using namespace til::pipeline;
  try {
    const ToaGenerateArgs a = parseToaGenerateArgs(argc, argv);
    if (a.help) {
      std::cout << kToaGenerateUsage;
      return 0;
    }
    runToaGenerate(a, std::string(TIL_SOURCE_DIR) + "/config/scenarios");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "toa_generate: error: " << e.what() << "\n";
    return 2;
  }
}
