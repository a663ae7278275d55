/// @file deployment.h
/// @brief The deployment file: which base stations exist, where they are and how they transmit. The one loader
///        of config/base_stations.yaml (and of any other deployment file) for every tool, test and node.
///
/// Format (every key is documented in config/base_stations.yaml):
/// @code
/// base_stations:
///   - {id: 1, position_m: [-10.0, -7.0, 2.0], prs_id: 1, comb_offset: 0}
///   - {id: 2, position_m: [7.0, 13.0, 3.0], prs_id: 2, comb_offset: 1, position_sigma_m: 0.05, clock_offset_ns: 3.0}
/// @endcode
/// "K base stations" always means the first K entries of the file, in file order.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/common/yaml_fields.h"

namespace til {

/// Largest PRS sequence id n_ID^PRS (TS 38.211 §7.4.1.7.2: 0..4095).
constexpr int kMaxPrsId = 4095;
/// Largest PRS comb size (TS 38.211: 2, 4, 6 or 12), so comb offsets are in 0..11 whatever the scenario.
constexpr int kMaxPrsCombSize = 12;

/// One base station of a deployment: position, PRS identity, and optional per-station uncertainties.
struct StationConfig {
  BaseStation bs;                          ///< id (>= 1) and antenna position in the world frame [m]
  int prs_id = 0;                          ///< PRS sequence id n_ID^PRS in 0..4095
  int comb_offset = 0;                     ///< PRS comb offset k_offset in 0..comb_size-1
  std::optional<double> position_sigma_m;  ///< 1-sigma of each position coordinate [m] (> 0), if known
  std::optional<double> clock_offset_ns;   ///< transmit clock offset [ns], if known (stored, not yet used)
  /// Calibrated constant range bias [m], if known: measured range = true range + range_bias_m (a UWB anchor that
  /// reads 0.25 m short has -0.25). Stored; applying it is the estimators' input path's job.
  std::optional<double> range_bias_m;
  std::optional<double> tx_power_dbm;      ///< transmit power over the carrier [dBm], 0..60 (radio link budget)
  std::optional<double> antenna_gain_dbi;  ///< BS antenna gain [dBi], -40..40 (radio link budget)
};

/// Load a deployment file; throws ConfigError listing every problem, each naming the file, line and entry:
/// missing or unknown keys, wrong types, duplicate ids, non-finite positions, non-positive sigmas, prs_id or
/// comb_offset out of range, two stations with the same PRS identity.
std::vector<StationConfig> loadDeployment(const std::string& path);
/// The same on a deployment's YAML text in a stream; name stands for it in the errors.
std::vector<StationConfig> loadDeployment(std::istream& in, const std::string& name);

/// The first k stations (k = 0: all of them); throws ConfigError naming `source` if k is negative or larger than
/// the set.
std::vector<StationConfig> firstStations(const std::vector<StationConfig>& all, int k, const std::string& source);

/// The stations with these ids, in the order of ids; throws ConfigError listing every id that is not in the set
/// (naming `source`) or appears twice.
std::vector<StationConfig> stationsWithIds(const std::vector<StationConfig>& all, const std::vector<int>& ids,
                                           const std::string& source);

/// firstStations(loadDeployment(path), k, path): what a tool's --bs-file FILE --num-bs K gives.
std::vector<StationConfig> loadStations(const std::string& path, int k = 0);

/// The positions alone (what the estimators need).
std::vector<BaseStation> positionsOf(const std::vector<StationConfig>& stations);

/// The calibrated range biases by station id (stations without range_bias_m are left out).
std::map<int, double> rangeBiasesOf(const std::vector<StationConfig>& stations);

/// The one place a calibrated range bias is applied: a kToa range to a station with a bias becomes
/// range_m - range_bias_m (measured = true + bias). Other types are left unchanged (a TDOA would need the difference
/// of two stations' biases, a pseudorange its clock terms). Returns true if r was changed.
bool removeRangeBias(const std::map<int, double>& bias_by_id, RangeMeasurement* r);

/// Write stations as a deployment file that loadDeployment() reads back to the same values (every optional key
/// that is set is written; 9 decimals). comment: lines written first, each prefixed with "# ". Throws ConfigError
/// naming the path if it cannot be written.
void writeDeployment(const std::string& path, const std::vector<StationConfig>& stations,
                     const std::vector<std::string>& comment = {});

/// Problems of a station set with PRS combs of size comb_size, each prefixed by name(i) of the station at index i:
/// ids (>= 1, distinct), prs_id and comb_offset ranges, distinct PRS identities, finite positions, sigma > 0,
/// finite clock offset and range bias. The loader (with kMaxPrsCombSize) and the radio layer (with its scenario's comb size) both
/// check through this function.
std::vector<std::string> stationProblems(const std::vector<StationConfig>& stations, int comb_size,
                                         const std::function<std::string(size_t)>& name);

}  // namespace til
