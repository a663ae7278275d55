// The default deployment (config/base_stations.yaml: the paper's BS1..BS5) for tests, read through the one loader.
#pragma once

#include <string>
#include <vector>

#include "toa_imu_localization/common/deployment.h"

namespace til::testing {

inline std::string defaultDeploymentFile() { return TIL_DEFAULT_BS_FILE; }
/// The first k stations of config/base_stations.yaml (with PRS ids and comb offsets).
inline std::vector<StationConfig> paperStations(int k = 5) { return loadStations(defaultDeploymentFile(), k); }
/// Their positions alone.
inline std::vector<BaseStation> paperPositions(int k = 5) { return positionsOf(paperStations(k)); }

}  // namespace til::testing
