// TOA generator: geometry (MRPT poses/points), PRS, channel, noise, correlation, detection.
#include "toa_imu_localization/radio/toa_generator.h"

#include <mrpt/math/CQuaternion.h>
#include <mrpt/math/TPoint3D.h>
#include <mrpt/poses/CPose3D.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "toa_imu_localization/radio/rng.h"

namespace til::radio {

struct ToaGenerator::Link {
  RadioBaseStation bs;
  PrsGrid grid;
  MultipathChannel channel;
  std::uint64_t noise_seed;
};

std::vector<std::string> ToaGeneratorConfig::validate() const {
  std::vector<std::string> p = scenario.validate();
  for (const auto& s : validateBaseStations(base_stations, scenario.prs)) p.push_back(s);
  if (!(epoch_rate_hz > 0.0 && epoch_rate_hz <= 1000.0)) p.push_back("epoch_rate_hz must be in (0, 1000] Hz");
  if (!antenna_in_body.allFinite()) p.push_back("antenna_in_body is not finite");
  return p;
}

std::vector<ReceiverState> sampleTrajectory(const Trajectory& gt, double rate_hz, const Vec3& antenna_in_body) {
  std::vector<ReceiverState> out;
  if (gt.size() < 2 || !(rate_hz > 0)) return out;
  // Antenna position at every ground-truth sample: p_antenna = T_world_body (+) antenna_in_body.
  std::vector<Vec3> pa(gt.size());
  for (size_t i = 0; i < gt.size(); ++i) {
    const auto& q = gt[i].q_world_body;
    const mrpt::poses::CPose3D T(mrpt::math::CQuaternionDouble(q.w(), q.x(), q.y(), q.z()), gt[i].p_body_in_world.x(),
                                 gt[i].p_body_in_world.y(), gt[i].p_body_in_world.z());
    const mrpt::math::TPoint3D g = T.composePoint(mrpt::math::TPoint3D(antenna_in_body.x(), antenna_in_body.y(), antenna_in_body.z()));
    pa[i] = Vec3(g.x, g.y, g.z);
  }
  const double t0 = gt.front().t_s, t1 = gt.back().t_s;
  size_t j = 0;
  for (long k = 0;; ++k) {
    const double t = t0 + static_cast<double>(k) / rate_hz;
    if (t > t1) break;
    while (j + 2 < gt.size() && gt[j + 1].t_s <= t) ++j;
    const double dt = gt[j + 1].t_s - gt[j].t_s;
    if (!(dt > 0)) continue;  // duplicate stamps: skip this epoch rather than divide by zero
    const double a = std::clamp((t - gt[j].t_s) / dt, 0.0, 1.0);
    ReceiverState s;
    s.t_s = t;
    s.p_rx_in_world = (1.0 - a) * pa[j] + a * pa[j + 1];
    s.v_rx_in_world = (pa[j + 1] - pa[j]) / dt;
    out.push_back(s);
  }
  return out;
}

void receivePrs(const std::vector<cd>& H, const PrsGrid& grid, double snr_db, RandomStream& noise, std::vector<cd>& y) {
  const double sigma = std::sqrt(std::pow(10.0, -snr_db / 10.0) / 2.0);  // per real component
  const int nsc = grid.num_subcarriers;
  y.resize(nsc);
  for (int k = 0; k < nsc; ++k) {
    const double nr = noise.normal(), ni = noise.normal();
    y[k] = H[k] * grid.value[k] + cd(sigma * nr, sigma * ni);
  }
}

ToaGenerator::ToaGenerator(const ToaGeneratorConfig& cfg) : cfg_(cfg) {
  throwIfProblems("invalid TOA generator configuration", cfg_.validate());
  for (const auto& b : cfg_.base_stations) {
    auto link = std::unique_ptr<Link>(new Link{b, buildPrsGrid(cfg_.scenario.prs, b.prs_id, b.comb_offset),
                                               MultipathChannel(cfg_.scenario.channel, cfg_.scenario.prs, b.bs.p_in_world, b.bs.id, cfg_.seed),
                                               streamSeed(cfg_.seed, b.bs.id, Stream::kNoise)});
    links_.push_back(std::move(link));
  }
  corr_ = std::make_unique<Correlator>(cfg_.scenario.prs, cfg_.scenario.detector);
}

ToaGenerator::~ToaGenerator() = default;

double ToaGenerator::crlbRangeStdM() const { return radio::crlbRangeStdM(cfg_.scenario.prs, cfg_.scenario.snr_db); }

ToaDiagnostics ToaGenerator::generateOne(size_t bs_index, double t_s, const Vec3& p, const Vec3& v, bool with_profile) {
  if (bs_index >= links_.size()) throw std::out_of_range("generateOne: bs_index out of range");
  Link& L = *links_[bs_index];
  const mrpt::math::TPoint3D p_bs(L.bs.bs.p_in_world.x(), L.bs.bs.p_in_world.y(), L.bs.bs.p_in_world.z());
  const double d = p_bs.distanceTo(mrpt::math::TPoint3D(p.x(), p.y(), p.z()));
  if (!(d >= cfg_.scenario.min_range_m) || !(d <= cfg_.scenario.max_range_m))
    throw std::invalid_argument("BS" + std::to_string(L.bs.bs.id) + " at distance " + std::to_string(d) +
                                " m from the receiver: outside [min_range_m, max_range_m] = [" +
                                std::to_string(cfg_.scenario.min_range_m) + ", " +
                                std::to_string(cfg_.scenario.max_range_m) + "] m");
  ToaDiagnostics out;
  out.paths = L.channel.paths(p, v);
  L.channel.frequencyResponse(L.grid, out.paths, h_);
  // Noise stream of (seed, BS, epoch): SplitMix64 of the BS's noise-stream seed xor the bits of t_s.
  std::uint64_t tbits;
  std::memcpy(&tbits, &t_s, sizeof tbits);
  RandomStream noise(splitmix64(L.noise_seed ^ tbits));
  receivePrs(h_, L.grid, cfg_.scenario.snr_db, noise, y_);
  corr_->correlate(y_, L.grid.value);
  out.detection = corr_->detect(cfg_.mode);
  if (with_profile) out.profile = corr_->profile();
  RangeMeasurement& m = out.meas;
  m.t_s = t_s;
  m.bs_id = L.bs.bs.id;
  m.true_range_m = d;
  m.detected = out.detection.detected;
  m.range_m = out.detection.range_m;
  m.sigma_m = out.detection.sigma_m;
  m.quality = out.detection.detected ? out.detection.peak_magnitude / out.detection.threshold : 0.0;
  return out;
}

std::vector<RangeMeasurement> ToaGenerator::generateEpoch(double t_s, const Vec3& p, const Vec3& v) {
  std::vector<RangeMeasurement> out;
  out.reserve(links_.size());
  for (size_t i = 0; i < links_.size(); ++i) out.push_back(generateOne(i, t_s, p, v).meas);
  return out;
}

std::vector<std::string> ToaGenerator::checkTrack(const std::vector<ReceiverState>& track) const {
  std::vector<std::string> p;
  for (const auto& L : links_) {
    double dmin = 1e300, dmax = 0.0, tmin = 0.0, tmax = 0.0;
    for (const auto& s : track) {
      const double d = (s.p_rx_in_world - L->bs.bs.p_in_world).norm();
      if (!std::isfinite(d)) {
        p.push_back("receiver position at t = " + std::to_string(s.t_s) + " s is not finite");
        break;
      }
      if (d < dmin) dmin = d, tmin = s.t_s;
      if (d > dmax) dmax = d, tmax = s.t_s;
    }
    const std::string n = "BS" + std::to_string(L->bs.bs.id);
    if (dmin < cfg_.scenario.min_range_m)
      p.push_back(n + " is at the receiver position (distance " + std::to_string(dmin) + " m at t = " +
                  std::to_string(tmin) + " s < min_range_m = " + std::to_string(cfg_.scenario.min_range_m) + " m)");
    if (dmax > cfg_.scenario.max_range_m)
      p.push_back(n + " distance " + std::to_string(dmax) + " m at t = " + std::to_string(tmax) +
                  " s exceeds max_range_m = " + std::to_string(cfg_.scenario.max_range_m) +
                  " m (the delay bound checked against the cyclic prefix)");
  }
  return p;
}

std::vector<RangeMeasurement> ToaGenerator::generateSeries(const Trajectory& gt) {
  const auto track = sampleTrajectory(gt, cfg_.epoch_rate_hz, cfg_.antenna_in_body);
  if (track.empty()) throw ConfigError("ground-truth trajectory: fewer than 2 poses, no TOA epoch to generate");
  throwIfProblems("receiver track incompatible with the configuration", checkTrack(track));
  std::vector<RangeMeasurement> out;
  out.reserve(track.size() * links_.size());
  for (const auto& s : track) {
    auto e = generateEpoch(s.t_s, s.p_rx_in_world, s.v_rx_in_world);
    out.insert(out.end(), e.begin(), e.end());
  }
  return out;
}

}  // namespace til::radio
