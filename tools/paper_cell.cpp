// paper_cell: one cell of the paper's evaluation (a scenario, a TOA detection mode and a seed, for several BS
// counts) on one EuRoC flight: experiment/paper_cell_tool.h. The experiment engine (scripts/experiment) runs the
// cells and assembles the sweep. See --help.
#include <iostream>

#include "toa_imu_localization/experiment/paper_cell_tool.h"

int main(int argc, char** argv) {
  using namespace til::pipeline;
  try {
    const PaperCellToolArgs a = parsePaperCellToolArgs(argc, argv, TIL_EUROC_DIR, TIL_DEFAULT_BS_FILE,
                                                       std::string(TIL_SOURCE_DIR) + "/config/scenarios");
    if (a.help) {
      std::cout << kPaperCellUsage;
      return 0;
    }
    return runPaperCellTool(a);
  } catch (const UsageError& e) {
    std::cerr << "paper_cell: " << e.what() << "\n" << kPaperCellUsage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "paper_cell: error: " << e.what() << "\n";
    return 1;
  }
}
