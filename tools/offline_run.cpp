// offline_run: run the TOA + IMU estimator on a recorded or synthetic flight and write trajectories, timings
// and metrics (experiment/offline_tool.h). See --help.
#include <iostream>

#include "toa_imu_localization/experiment/offline_tool.h"

int main(int argc, char** argv) {
  using namespace til::pipeline;
  try {
    const OfflineToolArgs a = parseOfflineToolArgs(argc, argv, TIL_SOURCE_DIR);
    if (a.help) {
      std::cout << kOfflineRunUsage;
      return 0;
    }
    return runOfflineTool(a);
  } catch (const UsageError& e) {
    std::cerr << "offline_run: " << e.what() << "\n(see --help)\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "offline_run: error: " << e.what() << "\n";
    return 1;
  }
}
