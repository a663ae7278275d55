#include "toa_imu_localization/estimation/problem_writer.h"

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <stdexcept>

#include "toa_imu_localization/io/json_io.h"
#include "toa_imu_localization/io/number_text.h"

namespace til {
namespace pipeline {

namespace fs = std::filesystem;

void writeProblem(const std::string& dir, const Estimator& est) {
  const NavState& x0 = est.initialState();
  fs::create_directories(dir);
  const auto& p = est.params();
  auto open = [&](const std::string& name) {
    std::ofstream f(dir + "/" + name);
    if (!f) throw std::runtime_error("cannot write " + dir + "/" + name);
    f << std::setprecision(17);
    return f;
  };
  // Format version 2 (docs/problem_format.md) describes every factor the estimator adds: TOA / RTT ranges,
  // pseudoranges, TDOA, range-bias and receiver clock states, the lever arm. What it cannot describe is not
  // written, so that no other solver silently solves a different problem: IMU pieces held across a gap (integrated
  // with the gap densities, which a solver with one covariance per interval cannot reproduce).
  // A folder reused from an earlier run must not keep that run's files.
  for (const char* name : {"NOT_WRITTEN.txt", "problem.json", "nodes.csv", "imu_intervals.csv", "ranges.csv"})
    fs::remove(dir + "/" + name);
  size_t gap_pieces = 0;
  for (const auto& iv : est.intervals())
    for (const auto& s : iv) gap_pieces += s.gap;
  if (est.bounded()) {
    open("NOT_WRITTEN.txt") << "The run used the bounded mode (smoother_window_s > 0): the nodes that left the "
                            << "window were marginalised, so the whole problem no longer exists and none was written.\n";
    return;
  }
  if (p.range_bias_model == "common") {
    open("NOT_WRITTEN.txt") << "The problem format has no common range offset (range_bias_model: common), so no "
                            << "problem was written.\n";
    return;
  }
  if (est.heightsUsed() > 0) {
    open("NOT_WRITTEN.txt") << "The problem format has no height factors; this run used " << est.heightsUsed()
                            << " downward ranges (max_height_range_m > 0), so no problem was written.\n";
    return;
  }
  if (gap_pieces > 0) {
    open("NOT_WRITTEN.txt") << "The problem format has one IMU noise density per interval; this run bridged "
                            << gap_pieces << " IMU piece(s) across a gap with imu_gap_*_noise_density, so no "
                            << "problem was written.\n";
    return;
  }
  {
    const Quat q(x0.pose.R_world_body);
    const auto vec = [](double x, double y, double z) { return Json::array({x, y, z}); };
    Json j;
    j["format_version"] = kProblemFormatVersion;
    j["gravity_mps2"] = -p.imu.gravity_world.z();
    j["imu"] = {{"gyro_noise_density", p.imu.gyro_noise_density},
                {"acc_noise_density", p.imu.acc_noise_density},
                {"gyro_random_walk", p.imu.gyro_random_walk},
                {"acc_random_walk", p.imu.acc_random_walk},
                {"integration_sigma", p.imu.integration_sigma}};
    j["base_stations"] = Json::array();
    for (const auto& b : p.base_stations) {
      const auto sig = p.bs_position_sigma_m.find(b.id);  // the deployment's position_sigma_m, as Estimator::initialize
      j["base_stations"].push_back({{"id", b.id},
                                    {"p", vec(b.p_in_world.x(), b.p_in_world.y(), b.p_in_world.z())},
                                    {"prior_sigma_m", sig == p.bs_position_sigma_m.end() ? p.bs_prior_sigma_m : sig->second},
                                    {"fixed", !p.stationIsVariable(b.id)}});
    }
    j["bs_prior_sigma_m"] = p.bs_prior_sigma_m;
    const Vec3& l = p.lever_arm_body_m;
    j["lever_arm_body_m"] = vec(l.x(), l.y(), l.z());
    j["range_bias"] = {{"model", p.range_bias_model},
                       {"prior_sigma_m", p.range_bias_sigma_m},
                       {"walk_m_per_sqrt_s", p.range_bias_walk},
                       {"tau_s", p.range_bias_tau_s},
                       {"mean_sigma_m", p.range_bias_mean_sigma_m}};
    j["clock"] = {{"model", p.clock_model},
                  {"offset_psd", p.clock_offset_psd},
                  {"drift_psd", p.clock_drift_psd},
                  {"prior_offset_sigma_m", p.clock_prior_offset_sigma_m},
                  {"prior_drift_sigma_mps", p.clock_prior_drift_sigma_mps}};
    j["range_robust_kernel"] = {{"name", p.range_robust_kernel}, {"threshold_sigmas", p.range_robust_threshold}};
    const Vec3& p0 = x0.pose.p_body_in_world;
    j["initial"] = {{"t_s", x0.t_s},
                    {"q_wxyz", Json::array({q.w(), q.x(), q.y(), q.z()})},
                    {"p", vec(p0.x(), p0.y(), p0.z())},
                    {"v", vec(x0.v_world.x(), x0.v_world.y(), x0.v_world.z())},
                    {"bias_gyro", vec(x0.bias[0], x0.bias[1], x0.bias[2])},
                    {"bias_acc", vec(x0.bias[3], x0.bias[4], x0.bias[5])}};
    j["prior_sigmas"] = {{"rot_rad", p.prior_rot_sigma_rad},
                         {"pos_m", p.prior_pos_sigma_m},
                         {"vel_mps", p.prior_vel_sigma_mps},
                         {"bias_gyro", p.prior_bias_gyro_sigma},
                         {"bias_acc", p.prior_bias_acc_sigma}};
    j["solver"] = {{"relinearize_threshold", p.smoother.relinearize_threshold},
                   {"relinearize_skip", p.smoother.relinearize_skip}};
    writeJsonFile(dir + "/problem.json", j);
  }
  // The CSV files: every number with 17 significant digits (%.17g, what reads back to the same double), a line at
  // a time (io/number_text.h).
  std::string line;
  auto num = [&](double v) {
    line += ',';
    io::appendGeneral(line, v, 17);
  };
  auto put = [&](std::ofstream& f) {
    line += '\n';
    f.write(line.data(), std::streamsize(line.size()));
    line.clear();
  };
  {
    std::ofstream f = open("nodes.csv");
    f << "index,t_s\n";
    for (size_t i = 0; i < est.numNodes(); ++i) {
      io::appendInt(line, int64_t(i));
      num(est.nodeTime(i));
      put(f);
    }
  }
  {
    std::ofstream f = open("imu_intervals.csv");
    f << "interval,dt_s,wx,wy,wz,ax,ay,az\n";
    const auto& iv = est.intervals();
    for (size_t i = 0; i < iv.size(); ++i)
      for (const auto& s : iv[i]) {
        io::appendInt(line, int64_t(i));
        for (const double v : {s.dt_s, s.gyro.x(), s.gyro.y(), s.gyro.z(), s.acc.x(), s.acc.y(), s.acc.z()}) num(v);
        put(f);
      }
  }
  {
    std::ofstream f = open("ranges.csv");
    f << "node,bs_id,range_m,sigma_m,type,ref_bs_id\n";
    for (const auto& nr : est.attachedRanges()) {
      const RangeMeasurement& r = nr.second;
      io::appendInt(line, int64_t(nr.first));
      line += ',';
      io::appendInt(line, r.bs_id);
      num(r.range_m);
      num(r.sigma_m);
      line += ',';
      line += measurementTypeName(r.type);
      line += ',';
      io::appendInt(line, r.type == MeasurementType::kTdoa ? r.ref_bs_id : 0);
      put(f);
    }
  }
}

}  // namespace pipeline
}  // namespace til
