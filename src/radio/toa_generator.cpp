// TOA generator: geometry (MRPT poses/points), PRS, channel, noise, correlation, detection.
#include "toa_imu_localization/radio/toa_generator.h"

#include <mrpt/math/CQuaternion.h>
#include <mrpt/math/TPoint3D.h>
#include <mrpt/poses/CPose3D.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

#include "toa_imu_localization/radio/propagation.h"
#include "toa_imu_localization/radio/rng.h"

namespace til::radio {

struct ToaGenerator::Link {
  RadioBaseStation bs;
  PrsGrid grid;
  MultipathChannel channel;
  std::uint64_t noise_seed;
  std::unique_ptr<MultipathChannel> nlos;  // the NLOS channel (los_mode != always)
  std::uint64_t los_seed = 0, sf_seed = 0, bs_clock_seed = 0;
  double bs_clock_const_ns = 0.0;
  double tx_power_dbm = 0.0, bs_gain_dbi = 0.0;
};

namespace {
constexpr double kClockStepS = 0.05;                 // grid of the receiver clock random walk [s]
constexpr std::uint64_t kRttNoiseKey = 0x52545455ull;  // noise key of the uplink (reverse) leg of an RTT
std::uint64_t bitsOf(double t) {
  std::uint64_t b;
  std::memcpy(&b, &t, sizeof b);
  return b;
}
}  // namespace

std::vector<std::string> ToaGeneratorConfig::validate() const {
  std::vector<std::string> p = scenario.validate();
  for (const auto& s : validateBaseStations(base_stations, scenario.prs)) p.push_back(s);
  for (const auto& b : base_stations) {
    if (b.tx_power_dbm && !(*b.tx_power_dbm >= 0.0 && *b.tx_power_dbm <= 60.0))
      p.push_back("BS" + std::to_string(b.bs.id) + ": tx_power_dbm = " + std::to_string(*b.tx_power_dbm) +
                  ": must be in [0, 60] dBm");
    if (b.antenna_gain_dbi && !(std::abs(*b.antenna_gain_dbi) <= 40.0))
      p.push_back("BS" + std::to_string(b.bs.id) + ": antenna_gain_dbi = " + std::to_string(*b.antenna_gain_dbi) +
                  ": must be in [-40, 40] dBi");
    for (const auto& o : scenario.environment.obstacles)
      if (o.contains(b.bs.p_in_world))
        p.push_back(scenario.environment.file + ": obstacle '" + o.name + "' contains BS" + std::to_string(b.bs.id) +
                    " at [" + std::to_string(b.bs.p_in_world.x()) + ", " + std::to_string(b.bs.p_in_world.y()) + ", " +
                    std::to_string(b.bs.p_in_world.z()) + "] m: a BS antenna must be outside every obstacle");
  }
  if (scenario.measurement_type == MeasurementType::kTdoa) {
    if (base_stations.size() < 2) p.push_back("measurement_type tdoa needs at least 2 base stations");
    bool found = scenario.tdoa_reference_bs == 0;
    for (const auto& b : base_stations) found = found || b.bs.id == scenario.tdoa_reference_bs;
    if (!found) p.push_back("tdoa_reference_bs = " + std::to_string(scenario.tdoa_reference_bs) + ": not among the BSs used");
  }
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
                                               streamSeed(cfg_.seed, b.bs.id, Stream::kNoise), nullptr, 0, 0, 0, 0.0, 0.0, 0.0});
    const ScenarioConfig& sc = cfg_.scenario;
    if (sc.los_mode != LosMode::kAlways)
      link->nlos = std::make_unique<MultipathChannel>(sc.nlos_channel, sc.prs, b.bs.p_in_world, b.bs.id, cfg_.seed,
                                                      Stream::kNlosClusters, Stream::kNlosLspField);
    link->los_seed = streamSeed(cfg_.seed, b.bs.id, Stream::kLosState);
    link->sf_seed = streamSeed(cfg_.seed, b.bs.id, Stream::kShadowFading);
    link->bs_clock_seed = streamSeed(cfg_.seed, b.bs.id, Stream::kBsClock);
    RandomStream bs_clock(link->bs_clock_seed);
    link->bs_clock_const_ns = b.clock_offset_ns.value_or(0.0) + sc.clocks.bs_offset_std_ns * bs_clock.normal();
    link->tx_power_dbm = b.tx_power_dbm.value_or(sc.link_budget.tx_power_dbm);
    link->bs_gain_dbi = b.antenna_gain_dbi.value_or(sc.link_budget.bs_antenna_gain_dbi);
    links_.push_back(std::move(link));
  }
  corr_ = std::make_unique<Correlator>(cfg_.scenario.prs, cfg_.scenario.detector);
}

ToaGenerator::~ToaGenerator() = default;

double ToaGenerator::crlbRangeStdM() const { return radio::crlbRangeStdM(cfg_.scenario.prs, cfg_.scenario.snr_db); }

bool ToaGenerator::losState(size_t bs_index, const Vec3& p, int* blocking, double* penetration_db) const {
  const Link& L = *links_.at(bs_index);
  const ScenarioConfig& sc = cfg_.scenario;
  if (blocking) *blocking = 0;
  if (penetration_db) *penetration_db = 0.0;
  switch (sc.los_mode) {
    case LosMode::kAlways: return true;
    case LosMode::kStatistical: {
      // TR 38.901 §7.6.3.1: LOS iff a spatially consistent uniform variable is below P_LOS. The uniform is the
      // normal CDF of a unit Gaussian field, so its marginal is exactly U(0, 1).
      const Vec3 dp = p - L.bs.bs.p_in_world;
      const double d2d = std::hypot(dp.x(), dp.y());
      const double pl = losProbability(sc.propagation, d2d, L.bs.bs.p_in_world.z(), p.z(), sc.clutter);
      return normalCdf(gaussianField(L.los_seed, p, sc.los_decorrelation_m)) < pl;
    }
    case LosMode::kGeometry: {
      const auto b = sc.environment.blocking(L.bs.bs.p_in_world, p);
      if (blocking) *blocking = static_cast<int>(b.size());
      if (penetration_db)
        for (int k : b) *penetration_db += sc.environment.obstacles[k].penetration_loss_db;
      return b.empty();
    }
  }
  return true;
}

double ToaGenerator::rxClockOffsetNs(double t) {
  const ClockConfig& k = cfg_.scenario.clocks;
  if (!clk_init_) {
    clk_init_ = true;
    clk_t0_ = t;
    clk_off_ = {k.rx_offset_ns};
    clk_drift_ = {k.rx_drift_ppb};
    clk_rs_ = std::make_unique<RandomStream>(streamSeed(cfg_.seed, 0, Stream::kRxClock));
  }
  if (t <= clk_t0_) return clk_off_[0] + clk_drift_[0] * (t - clk_t0_);  // before the anchor: drift only
  const double u = (t - clk_t0_) / kClockStepS;
  const size_t i = static_cast<size_t>(std::floor(u));
  const double sq = std::sqrt(kClockStepS);
  while (clk_off_.size() < i + 2) {  // offset [ns] += drift [ns/s] dt + white; drift [ppb] += white
    const double x = clk_off_.back(), d = clk_drift_.back();
    const double wx = clk_rs_->normal(), wd = clk_rs_->normal();
    clk_off_.push_back(x + d * kClockStepS + k.rx_offset_rw_ns * sq * wx);
    clk_drift_.push_back(d + k.rx_drift_rw_ppb * sq * wd);
  }
  const double a = u - static_cast<double>(i);
  return (1.0 - a) * clk_off_[i] + a * clk_off_[i + 1];
}

double ToaGenerator::bsClockOffsetNs(size_t bs_index, double t) const {
  const Link& L = *links_.at(bs_index);
  return L.bs_clock_const_ns + cfg_.scenario.clocks.bs_jitter_ns * hashedNormal(L.bs_clock_seed, bitsOf(t));
}

ToaDiagnostics ToaGenerator::detectLink(size_t bs_index, double t_s, const Vec3& p, const Vec3& v, bool with_profile,
                                        std::uint64_t noise_key) {
  if (bs_index >= links_.size()) throw std::out_of_range("generateOne: bs_index out of range");
  Link& L = *links_[bs_index];
  const ScenarioConfig& sc = cfg_.scenario;
  const mrpt::math::TPoint3D p_bs(L.bs.bs.p_in_world.x(), L.bs.bs.p_in_world.y(), L.bs.bs.p_in_world.z());
  const double d = p_bs.distanceTo(mrpt::math::TPoint3D(p.x(), p.y(), p.z()));
  if (!(d >= sc.min_range_m) || !(d <= sc.max_range_m))
    throw std::invalid_argument("BS" + std::to_string(L.bs.bs.id) + " at distance " + std::to_string(d) +
                                " m from the receiver: outside [min_range_m, max_range_m] = [" +
                                std::to_string(sc.min_range_m) + ", " +
                                std::to_string(sc.max_range_m) + "] m");
  ToaDiagnostics out;
  double penetration_db = 0.0;
  out.los = losState(bs_index, p, &out.blocking_obstacles, &penetration_db);
  if (out.los) out.paths = L.channel.paths(p, v);
  else
    out.paths = L.nlos->nlosPaths(p, v, sc.los_mode == LosMode::kGeometry ? penetration_db : sc.nlos_direct_path_loss_db);
  L.channel.frequencyResponse(L.grid, out.paths, h_);
  double snr_db = sc.snr_db;
  if (sc.link_budget.enabled) {
    const LinkBudgetConfig& lb = sc.link_budget;
    const double fc = sc.channel.carrier_ghz;
    double pl = out.los ? pathLossLosDb(sc.propagation, d, fc) : pathLossNlosDb(sc.propagation, d, fc);
    if (lb.shadow_fading)
      pl += shadowFadingStdDb(sc.propagation, out.los) *
            gaussianField(L.sf_seed, p, out.los ? lb.sf_decorrelation_los_m : lb.sf_decorrelation_nlos_m, out.los ? 0 : 1);
    // Energy per resource element: the transmit power spread evenly over the 12 num_rb subcarriers of the carrier.
    const double epre = L.tx_power_dbm - 10.0 * std::log10(12.0 * sc.prs.num_rb);
    out.path_loss_db = pl;
    out.rsrp_dbm = epre + L.bs_gain_dbi + lb.ue_antenna_gain_dbi - pl;
    snr_db = out.rsrp_dbm - noisePerReDbm(sc.prs.scs_khz * 1e3, lb.noise_figure_db);
  }
  out.snr_db = snr_db;
  // Noise stream of (seed, BS, epoch): SplitMix64 of the BS's noise-stream seed xor the bits of t_s (xor the key
  // of the leg: 0 for the downlink).
  RandomStream noise(splitmix64(L.noise_seed ^ bitsOf(t_s) ^ noise_key));
  receivePrs(h_, L.grid, snr_db, noise, y_);
  corr_->correlate(y_, L.grid.value);
  out.detection = corr_->detect(cfg_.mode);
  if (with_profile) out.profile = corr_->profile();
  RangeMeasurement& m = out.meas;
  m.t_s = t_s;
  m.bs_id = L.bs.bs.id;
  m.true_range_m = d;
  m.los_truth = out.los ? LosTruth::kLos : LosTruth::kNlos;
  m.detected = out.detection.detected;
  m.range_m = out.detection.range_m;
  m.sigma_m = out.detection.sigma_m;
  if (!out.los && m.detected) {  // the NLOS multipath term replaces the LOS one
    const double mp = sc.detector.multipath_sigma_m, mn = sc.nlos_multipath_sigma_m;
    m.sigma_m = std::sqrt(std::max(0.0, m.sigma_m * m.sigma_m - mp * mp) + mn * mn);
  }
  m.quality = out.detection.detected ? out.detection.peak_magnitude / out.detection.threshold : 0.0;
  if (out.detection.detected) {
    // The path's correlation magnitude at the estimated delay (refined) or at the integer peak (paper).
    const double a = out.detection.path_magnitude;
    out.path_snr_db = 10.0 * std::log10(a * a / std::max(out.detection.noise_power, 1e-300) / sc.prs.numSubcarriers());
  } else {
    out.path_snr_db = std::numeric_limits<double>::quiet_NaN();
  }
  double first = 1e300;
  for (const auto& path : out.paths) first = std::min(first, path.delay_s);
  out.first_path_excess_m = (first - d / til::kSpeedOfLight) * til::kSpeedOfLight;
  out.toa_range_m = m.range_m;
  return out;
}

ToaDiagnostics ToaGenerator::generateOne(size_t bs_index, double t_s, const Vec3& p, const Vec3& v, bool with_profile) {
  ToaDiagnostics out = detectLink(bs_index, t_s, p, v, with_profile, 0);
  const ScenarioConfig& sc = cfg_.scenario;
  if (sc.measurement_type == MeasurementType::kPseudorange) out.meas.type = MeasurementType::kPseudorange;
  if (sc.clocks.any()) {
    // Pseudorange: rho = c (tau + delta_rx - delta_bs) (the receiver time-stamps the arrival with its clock, the BS
    // the transmission with its own).
    out.rx_clock_offset_ns = rxClockOffsetNs(t_s);
    out.bs_clock_offset_ns = bsClockOffsetNs(bs_index, t_s);
    const double c_ns = til::kSpeedOfLight * 1e-9;
    out.meas.range_m += c_ns * (out.rx_clock_offset_ns - out.bs_clock_offset_ns);
    const double j = c_ns * sc.clocks.bs_jitter_ns;
    out.meas.sigma_m = std::sqrt(out.meas.sigma_m * out.meas.sigma_m + j * j);
  }
  return out;
}

std::vector<ToaDiagnostics> ToaGenerator::generateReports(double t_s, const Vec3& p, const Vec3& v) {
  std::vector<ToaDiagnostics> r;
  r.reserve(links_.size());
  for (size_t i = 0; i < links_.size(); ++i) r.push_back(generateOne(i, t_s, p, v));
  const ScenarioConfig& sc = cfg_.scenario;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (sc.measurement_type == MeasurementType::kTdoa) {
    size_t ref = 0;
    for (size_t i = 0; i < links_.size(); ++i)
      if (links_[i]->bs.bs.id == sc.tdoa_reference_bs) ref = i;
    std::vector<ToaDiagnostics> out;
    for (size_t i = 0; i < r.size(); ++i) {
      if (i == ref) continue;
      ToaDiagnostics o = r[i];
      const RangeMeasurement &a = r[i].meas, &b = r[ref].meas;
      o.meas.type = MeasurementType::kTdoa;
      o.meas.ref_bs_id = b.bs_id;
      o.meas.detected = a.detected && b.detected;
      o.meas.range_m = o.meas.detected ? a.range_m - b.range_m : nan;
      o.meas.true_range_m = a.true_range_m - b.true_range_m;
      o.meas.los_truth = r[i].los && r[ref].los ? LosTruth::kLos : LosTruth::kNlos;  // NLOS if either link is
      o.meas.sigma_m = std::hypot(a.sigma_m, b.sigma_m);
      o.meas.quality = std::min(a.quality, b.quality);
      out.push_back(std::move(o));
    }
    return out;
  }
  if (sc.measurement_type == MeasurementType::kRtt) {
    const double c_ns = til::kSpeedOfLight * 1e-9;
    for (size_t i = 0; i < r.size(); ++i) {
      // Reverse leg: the same channel (reciprocity), its own noise; the receiver's clock cancels, and so does the
      // constant BS offset. Left: the BS timing jitter at transmission and at reception, and the turnaround time
      // measured with the drifting receiver clock.
      const ToaDiagnostics back = detectLink(i, t_s, p, v, false, kRttNoiseKey);
      RangeMeasurement& m = r[i].meas;
      const double j1 = sc.clocks.bs_jitter_ns * hashedNormal(links_[i]->bs_clock_seed, bitsOf(t_s));
      const double j2 = sc.clocks.bs_jitter_ns * hashedNormal(links_[i]->bs_clock_seed, bitsOf(t_s) ^ kRttNoiseKey);
      double drift_ppb = 0.0;
      if (sc.clocks.rtt_turnaround_us != 0.0) {
        const double h = 1e-3;
        drift_ppb = (rxClockOffsetNs(t_s + h) - rxClockOffsetNs(t_s)) / h;  // ns per s
      }
      m.type = MeasurementType::kRtt;
      m.detected = r[i].detection.detected && back.detection.detected;
      m.range_m = m.detected ? 0.5 * (r[i].toa_range_m + back.toa_range_m) + 0.5 * c_ns * (j2 - j1) +
                                   0.5 * til::kSpeedOfLight * drift_ppb * 1e-9 * sc.clocks.rtt_turnaround_us * 1e-6
                             : nan;
      const double sj = c_ns * sc.clocks.bs_jitter_ns;
      m.sigma_m = 0.5 * std::sqrt(r[i].detection.sigma_m * r[i].detection.sigma_m +
                                  back.detection.sigma_m * back.detection.sigma_m + 2.0 * sj * sj);
      if (!r[i].los && m.detected) m.sigma_m = std::max(m.sigma_m, sc.nlos_multipath_sigma_m);
      m.quality = std::min(m.quality, back.meas.quality);
      r[i].rx_clock_offset_ns = 0.0;
      r[i].bs_clock_offset_ns = 0.5 * (j2 - j1);
    }
  }
  return r;
}

std::vector<RangeMeasurement> ToaGenerator::generateEpoch(double t_s, const Vec3& p, const Vec3& v) {
  std::vector<RangeMeasurement> out;
  out.reserve(links_.size());
  if (!cfg_.scenario.realistic()) {
    for (size_t i = 0; i < links_.size(); ++i) out.push_back(generateOne(i, t_s, p, v).meas);
    return out;
  }
  for (auto& r : generateReports(t_s, p, v)) out.push_back(r.meas);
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
