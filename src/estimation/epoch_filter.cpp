#include "toa_imu_localization/estimation/epoch_filter.h"

#include <chrono>
#include <map>
#include <cmath>
#include <stdexcept>

namespace til {
namespace baseline {

std::vector<std::string> EpochInputParams::validate() const {
  std::vector<std::string> p = imu.validate();
  for (const auto& s : grid().validate("node_rate_hz", "epoch")) p.push_back(s);
  return p;
}

ParamTable imuNoiseTable(backend::ImuNoiseParams* imu) {
  ParamTable t;
  t.add("gyro_noise_density", &imu->gyro_noise_density)
      .add("acc_noise_density", &imu->acc_noise_density)
      .add("gyro_random_walk", &imu->gyro_random_walk)
      .add("acc_random_walk", &imu->acc_random_walk)
      .add("gravity_mps2", ParamTable::Number{[imu] { return -imu->gravity_world.z(); },
                                              [imu](double g) { imu->gravity_world = Vec3(0, 0, -g); }});
  return t;
}

ParamTable EpochInputParams::table() {
  ParamTable t = imuNoiseTable(&imu);
  t.add("node_rate_hz", &epoch_rate_hz)
      .add("range_time_tolerance_s", &range_time_tolerance_s)
      .add("range_sigma_floor_m", &range_sigma_floor_m)
      .add("max_range_m", &max_range_m)
      .add("max_imu_gap_s", &max_imu_gap_s);
  return t;
}

EpochGridParams EpochInputParams::grid() const {
  return {epoch_rate_hz, range_time_tolerance_s, range_sigma_floor_m, max_range_m, max_imu_gap_s, base_stations};
}

EpochFilterBase::EpochFilterBase(const EpochInputParams& p) : in_(p) {
  throwIfInvalid("baseline input parameters", in_.validate());
  for (const auto& bs : in_.base_stations) bs_by_id_[bs.id] = bs.p_in_world;
}

void EpochFilterBase::initialize(const NavState& x0) {
  if (initialized_) throw std::logic_error(name() + ": initialize called twice");
  initialized_ = true;
  start(x0);
  trajectory_.push_back(x0);
}

std::optional<StreamUpdate> EpochFilterBase::step(const Epoch& e) {
  if (!initialized_) throw std::logic_error(name() + ": step before initialize");
  // A filter cannot go back: a range for an epoch already processed is dropped (the graph would still use it);
  // epoch 0 is the given initial state, its ranges are accepted and not used (counted in diagnostics).
  for (const auto& kr : e.late) {
    if (kr.first == 0) ++ranges_at_start_;
    else
      reject("range_too_late", "range to BS " + std::to_string(kr.second.bs_id) + " at t=" +
                                   std::to_string(kr.second.t_s) + ": its epoch was already processed");
  }
  StreamUpdate u;
  const auto t_start = std::chrono::steady_clock::now();
  const auto st = advance(e.t_s, e.imu, e.ranges, &u.status);
  u.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_start).count();
  if (!st) return std::nullopt;
  u.epoch = e.index;
  u.t_s = e.t_s;
  u.state = *st;
  u.num_ranges = e.ranges.size();
  trajectory_.push_back(*st);
  return u;
}

}  // namespace baseline
}  // namespace til
