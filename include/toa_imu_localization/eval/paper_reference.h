/// @file paper_reference.h
/// @brief The reference paper's published numbers in one place: Table II (TOA range error per BS), Table III (pose
///        errors per scenario and BS count) and its solver timing. Used by the experiment tool to put the paper's
///        value beside ours.
///
/// Source: Kabiri, Cimarelli, Bavle, Sanchez-Lopez, Voos, "Pose Graph Optimization for a MAV Indoor Localization
/// Fusing 5GNR TOA with an IMU", arXiv 2306.09826 (2023), Tables II and III and Sec. V; transcribed in
/// ../shared/reference/PAPER_FACTS.md.
#pragma once

#include <array>
#include <cmath>
#include <string>

namespace til {
namespace eval {
namespace paper {

/// Scenario names as in config/scenarios/NAME.yaml, in the paper's table order.
inline const std::array<std::string, 3>& scenarioNames() {
  static const std::array<std::string, 3> names = {"quadriga_industrial_los", "3gpp_38901_indoor_los",
                                                   "mmmagic_indoor_los"};
  return names;
}

/// The paper's row labels.
inline std::string scenarioLabel(const std::string& name) {
  if (name == "quadriga_industrial_los") return "QuaDRiGa-Industrial-LOS";
  if (name == "3gpp_38901_indoor_los") return "3GPP-38.901-Indoor-LOS";
  if (name == "mmmagic_indoor_los") return "mmMAGIC-Indoor-LOS";
  return name;
}

/// Table II: mean and std of (TOA-derived distance - true distance) to BS1..BS5 [m].
struct TableIIRow {
  std::array<double, 5> mean_m;
  std::array<double, 5> std_m;
};

/// Table III: one scenario / BS-count row.
struct TableIIIRow {
  double ate_m, ex_m, ey_m, ez_m, rpe_t_m, rpe_r_deg;
};

/// False for an unknown scenario.
inline bool tableII(const std::string& scenario, TableIIRow* row) {
  if (scenario == "quadriga_industrial_los")
    *row = {{0.128, -0.044, 0.005, -0.080, -0.022}, {0.568, 0.810, 0.763, 0.872, 0.717}};
  else if (scenario == "3gpp_38901_indoor_los")
    *row = {{-0.024, -0.021, -0.059, 0.040, -0.059}, {0.344, 0.368, 0.351, 0.394, 0.369}};
  else if (scenario == "mmmagic_indoor_los")
    *row = {{0.0021, 0.0103, -0.007, 0.0032, -0.0104}, {0.1845, 0.1709, 0.1728, 0.1592, 0.1763}};
  else
    return false;
  return true;
}

/// False for an unknown scenario or a BS count outside 2..5.
inline bool tableIII(const std::string& scenario, int num_bs, TableIIIRow* row) {
  static const TableIIIRow industrial[4] = {{3.7290, 0.7326, 1.1775, 3.4615, 0.0174, 0.3979},
                                            {1.2566, 0.2978, 0.1910, 1.2058, 0.0113, 0.3984},
                                            {1.5274, 0.2230, 0.1588, 1.5026, 0.0091, 0.4175},
                                            {0.6791, 0.2431, 0.1553, 0.6147, 0.0082, 0.4142}};
  static const TableIIIRow gpp[4] = {{2.5805, 1.0242, 1.6213, 1.7266, 0.0182, 0.3979},
                                     {1.1189, 0.1935, 0.1225, 1.0952, 0.0083, 0.3979},
                                     {0.3787, 0.1757, 0.1147, 0.3152, 0.0070, 0.4114},
                                     {0.2583, 0.1717, 0.0970, 0.1668, 0.0066, 0.4487}};
  static const TableIIIRow mmmagic[4] = {{1.9861, 0.7814, 1.0087, 1.5220, 0.0104, 0.3978},
                                         {1.2447, 0.1228, 0.0522, 1.2375, 0.0065, 0.4378},
                                         {0.1432, 0.0576, 0.0468, 0.1225, 0.0055, 0.4468},
                                         {0.1312, 0.0516, 0.0422, 0.1131, 0.0052, 0.4571}};
  if (num_bs < 2 || num_bs > 5) return false;
  const TableIIIRow* t = nullptr;
  if (scenario == "quadriga_industrial_los") t = industrial;
  else if (scenario == "3gpp_38901_indoor_los") t = gpp;
  else if (scenario == "mmmagic_indoor_los") t = mmmagic;
  else return false;
  *row = t[num_bs - 2];
  return true;
}

/// Solver timing of the paper (Sec. V, 144 s trajectory, Intel i9-10885H, "partially implemented in Python").
constexpr double kTimingSum_s = 5.203;
constexpr double kTimingMean_ms = 3.6;
constexpr double kTimingMedian_ms = 2.9;

/// This project's ATE targets with the refined TOA detector and 5 BSs (issue 5) [m]; NaN-free: 0 means none.
inline double refinedTarget5Bs(const std::string& scenario) {
  if (scenario == "mmmagic_indoor_los") return 0.05;
  if (scenario == "3gpp_38901_indoor_los") return 0.10;
  if (scenario == "quadriga_industrial_los") return 0.25;
  return 0.0;
}

/// The ATE a run is held to [m]: with the paper's TOA mode the paper's Table III value, with the refined mode and
/// 5 BSs refinedTarget5Bs(); NaN where there is none.
inline double targetAte(const std::string& scenario, const std::string& mode, int num_bs) {
  if (mode == "paper") {
    TableIIIRow row;
    return tableIII(scenario, num_bs, &row) ? row.ate_m : NAN;
  }
  if (mode == "refined" && num_bs == 5) {
    const double t = refinedTarget5Bs(scenario);
    return t > 0 ? t : NAN;
  }
  return NAN;
}

}  // namespace paper
}  // namespace eval
}  // namespace til
