// consistency: Monte-Carlo covariance consistency of the graph estimator on the synthetic flight. For seeds
// 1..N it measures the NEES of the online (newest node) and smoothed position covariances and compares the
// smoothed error with the posterior Cramer-Rao bound (experiment/consistency_tool.h). See --help.
#include <iostream>

#include "toa_imu_localization/experiment/consistency_tool.h"

int main(int argc, char** argv) {
  using namespace til::pipeline;
  try {
    const ConsistencyToolArgs a = parseConsistencyToolArgs(argc, argv, TIL_DEFAULT_BS_FILE);
    if (a.help) {
      std::cout << kConsistencyUsage;
      return 0;
    }
    return runConsistencyTool(a);
  } catch (const UsageError& e) {
    std::cerr << "consistency: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "consistency: " << e.what() << "\n";
    return 1;
  }
}
