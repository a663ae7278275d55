#include "toa_imu_localization/estimation/particle_filter.h"

#include <mrpt/bayes/CParticleFilter.h>
#include <mrpt/bayes/CParticleFilterData.h>
#include <mrpt/random/RandomGenerators.h>

#include <cmath>
#include <set>
#include <tuple>

#include "toa_imu_localization/estimation/multilateration.h"
#include "toa_imu_localization/common/so3.h"

namespace til {
namespace baseline {

using mrpt::bayes::CParticleFilter;
using mrpt::bayes::particle_storage_mode;

namespace {

CParticleFilter::TParticleResamplingAlgorithm resamplingFromString(const std::string& s) {
  if (s == "multinomial") return CParticleFilter::prMultinomial;
  if (s == "residual") return CParticleFilter::prResidual;
  if (s == "stratified") return CParticleFilter::prStratified;
  if (s == "systematic") return CParticleFilter::prSystematic;
  throw std::invalid_argument("pf: resampling must be multinomial, residual, stratified or systematic, got '" + s + "'");
}

}  // namespace

ParamTable PfParams::table() {
  ParamTable t = input.table();
  t.add("model", &model).add("particles", &particles).add("resampling", &resampling).add("beta", &beta);
  t.add("pow_factor", &pow_factor).add("adaptive", &adaptive).add("kld_bin_m", &kld_bin_m);
  t.add("kld_epsilon", &kld_epsilon).add("kld_z", &kld_z).add("kld_min_particles", &kld_min_particles);
  t.add("kld_max_particles", &kld_max_particles).add("acc_noise", &acc_noise).add("acc_noise_z", &acc_noise_z);
  t.add("gyro_noise", &gyro_noise).add("yaw_noise", &yaw_noise).add("acc_bias_rw", &acc_bias_rw);
  t.add("gyro_bias_rw", &gyro_bias_rw).add("pos_jitter", &pos_jitter).add("range_sigma_scale", &range_sigma_scale);
  t.add("likelihood_floor_sigmas", &likelihood_floor_sigmas).add("init_pos_sigma_m", &init_pos_sigma_m);
  t.add("init_vel_sigma_mps", &init_vel_sigma_mps).add("init_rot_sigma_rad", &init_rot_sigma_rad);
  t.add("init_bias_gyro_sigma", &init_bias_gyro_sigma).add("init_bias_acc_sigma", &init_bias_acc_sigma);
  t.add("reinit_pos_sigma_m", &reinit_pos_sigma_m).add("reinit_vel_sigma_mps", &reinit_vel_sigma_mps);
  t.add("reinit_after_collapses", &reinit_after_collapses).add("seed", &seed);
  return t;
}

std::vector<std::string> PfParams::validate() const {
  std::vector<std::string> p = input.validate();
  try {
    resamplingFromString(resampling);
  } catch (const std::exception& e) {
    p.push_back(e.what());
  }
  if (model != "rao_blackwellized" && model != "sir")
    p.push_back("model must be rao_blackwellized or sir, got '" + model + "'");
  if (particles < 1) p.push_back("particles must be >= 1");
  if (!(beta >= 0.0 && beta <= 1.0)) p.push_back("beta must be in [0, 1]");
  auto positive = [&](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be positive and finite");
  };
  auto nonneg = [&](double v, const char* name) {
    if (!(v >= 0.0) || !std::isfinite(v)) p.push_back(std::string(name) + " must be non-negative and finite");
  };
  positive(pow_factor, "pow_factor");
  positive(range_sigma_scale, "range_sigma_scale");
  positive(likelihood_floor_sigmas, "likelihood_floor_sigmas");
  positive(kld_bin_m, "kld_bin_m");
  positive(kld_epsilon, "kld_epsilon");
  for (auto [v, n] : {std::pair{acc_noise, "acc_noise"}, {gyro_noise, "gyro_noise"}, {yaw_noise, "yaw_noise"}, {acc_bias_rw, "acc_bias_rw"},
                      {gyro_bias_rw, "gyro_bias_rw"}, {pos_jitter, "pos_jitter"}, {init_pos_sigma_m, "init_pos_sigma_m"},
                      {init_vel_sigma_mps, "init_vel_sigma_mps"}, {init_rot_sigma_rad, "init_rot_sigma_rad"},
                      {init_bias_gyro_sigma, "init_bias_gyro_sigma"}, {init_bias_acc_sigma, "init_bias_acc_sigma"},
                      {reinit_pos_sigma_m, "reinit_pos_sigma_m"}, {reinit_vel_sigma_mps, "reinit_vel_sigma_mps"}})
    nonneg(v, n);
  if (kld_min_particles < 1 || kld_max_particles < kld_min_particles)
    p.push_back("kld_min_particles must be >= 1 and <= kld_max_particles");
  if (reinit_after_collapses < 1) p.push_back("reinit_after_collapses must be >= 1");
  return p;
}

// The particle set in MRPT's form: the list and the weight bookkeeping from CParticleFilterData /
// CParticleFilterDataImpl, our prediction + weighting in prediction_and_update_pfStandardProposal.
class PfCloud : public mrpt::bayes::CParticleFilterData<PfParticle, particle_storage_mode::VALUE>,
                public mrpt::bayes::CParticleFilterDataImpl<
                    PfCloud, mrpt::bayes::CParticleFilterData<PfParticle, particle_storage_mode::VALUE>::CParticleList> {
 public:
  explicit PfCloud(ParticleFilter* owner) : owner_(owner) {}

  // What the next executeOn propagates with and weighs by (the "action" and "observation").
  const backend::Preintegration* pim = nullptr;
  const std::vector<RangeMeasurement>* ranges = nullptr;
  // Outputs of the last weighting.
  bool collapsed = false;
  bool kld_resampled = false;

 protected:
  void prediction_and_update_pfStandardProposal(const mrpt::obs::CActionCollection*, const mrpt::obs::CSensoryFrame*,
                                                const CParticleFilter::TParticleFilterOptions& opt) override {
    const PfParams& P = owner_->p_;
    auto& rng = owner_->rng_;
    std::normal_distribution<double> N01(0.0, 1.0);
    auto nvec = [&]() { return Vec3(N01(rng), N01(rng), N01(rng)); };
    const bool rb = owner_->rao_blackwellized_;
    // 1) Propagation with the preintegrated IMU increments (each particle with its own bias) + process noise.
    if (pim && pim->deltaT() > 0.0) {
      const double dt = pim->deltaT();
      const double sa = P.acc_noise / std::sqrt(dt);  // std of the interval-constant white acceleration (sir)
      const double qa = P.acc_noise * P.acc_noise;
      const double qaz = P.acc_noise_z < 0.0 ? qa : P.acc_noise_z * P.acc_noise_z;
      const double saz = std::sqrt(qaz / dt);
      const double sth = P.gyro_noise * std::sqrt(dt);
      const double syaw = P.yaw_noise * std::sqrt(dt);
      const double sbg = P.gyro_bias_rw * std::sqrt(dt), sba = P.acc_bias_rw * std::sqrt(dt);
      const double sp = P.pos_jitter * std::sqrt(dt);
      // rao_blackwellized: the white-acceleration covariance (continuous white noise integrated over dt, per world
      // axis), the accelerometer bias random walk and the position jitter.
      Mat9 Q = Mat9::Zero();
      const Vec3 q(qa, qa, qaz);
      for (int k = 0; k < 3; ++k) {
        Q(k, k) = q(k) * dt * dt * dt / 3.0 + sp * sp;
        Q(k, 3 + k) = Q(3 + k, k) = q(k) * dt * dt / 2.0;
        Q(3 + k, 3 + k) = q(k) * dt;
        Q(6 + k, 6 + k) = sba * sba;
      }
      for (auto& part : m_particles) {
        PfParticle& x = part.d;
        Vec6 b;
        b << x.bg, x.ba;
        Pose3 Tj;
        Vec3 vj;
        pim->predict(Pose3{x.R, x.p}, x.v, b, &Tj, &vj);
        if (rb) {
          Mat9 F = Mat9::Identity();
          F.block<3, 3>(0, 3) = dt * Mat3::Identity();
          F.block<3, 3>(0, 6) = x.R * pim->dP_dba();
          F.block<3, 3>(3, 6) = x.R * pim->dV_dba();
          x.P = F * x.P * F.transpose() + Q;
          x.P = 0.5 * (x.P + x.P.transpose());
          x.p = Tj.p_body_in_world;
          x.v = vj;
        } else {
          Vec3 a = nvec();
          a.x() *= sa;
          a.y() *= sa;
          a.z() *= saz;
          x.p = Tj.p_body_in_world + 0.5 * a * dt * dt + sp * nvec();
          x.v = vj + a * dt;
          x.ba += sba * nvec();
        }
        x.R = so3::Exp(Vec3(0.0, 0.0, syaw * N01(rng))) * Tj.R_world_body * so3::Exp(sth * nvec());
        x.bg += sbg * nvec();
      }
    }
    // 2) Weighting by the TOA / TDOA likelihood (robust floor), in MRPT's log-weights; rao_blackwellized: each
    //    range also updates the particle's EKF (sequential scalar updates, relinearised after each).
    collapsed = false;
    kld_resampled = false;
    if (!ranges || ranges->empty()) return;
    const double floor2 = P.likelihood_floor_sigmas * P.likelihood_floor_sigmas;
    // bs, reference bs (a TDOA's; NaN otherwise), range or range difference, sigma^2.
    std::vector<std::tuple<Vec3, Vec3, double, double>> obs;
    for (const auto& r : *ranges) {
      const double sig = r.sigma_m * P.range_sigma_scale;
      const Vec3 ref = r.type == MeasurementType::kTdoa ? owner_->stations().at(r.ref_bs_id) : Vec3::Constant(NAN);
      obs.emplace_back(owner_->stations().at(r.bs_id), ref, r.range_m, sig * sig);
    }
    std::vector<double> ll(m_particles.size());
    bool any_inlier = false;  // any range within the floor for any particle (only those update the EKFs)
    for (size_t i = 0; i < m_particles.size(); ++i) {
      PfParticle& x = m_particles[i].d;
      double s = 0.0;
      for (const auto& [bs, ref, r, var] : obs) {
        // TOA: h = |p - bs|, H = [u^T 0 0]; TDOA: h = |p - bs| - |p - ref|, H = [(u_bs - u_ref)^T 0 0].
        const Vec3 d = x.p - bs;
        double h = d.norm();
        Vec3 u = h > 1e-9 ? Vec3(d / h) : Vec3::UnitX();
        if (ref.allFinite()) {
          const Vec3 dr = x.p - ref;
          const double hr = dr.norm();
          h -= hr;
          u -= hr > 1e-9 ? Vec3(dr / hr) : Vec3::UnitX();
        }
        const Vec9 PHt = x.P.leftCols<3>() * u;  // P H^T, H = [u^T 0 0]
        const double S = u.dot(PHt.head<3>()) + var;
        const double y = r - h, e2 = y * y / S;
        if (e2 > floor2) {
          s += -0.5 * floor2 - 0.5 * std::log(S);
          continue;
        }
        any_inlier = true;
        s += -0.5 * e2 - 0.5 * std::log(S);
        if (!rb) continue;
        const Vec9 K = PHt / S;
        x.p += K.head<3>() * y;
        x.v += K.segment<3>(3) * y;
        x.ba += K.tail<3>() * y;
        x.P -= K * PHt.transpose();  // (I - K H) P = P - K (P H^T)^T
        x.P = 0.5 * (x.P + x.P.transpose());
      }
      ll[i] = s;
    }
    if (!any_inlier) {
      collapsed = true;  // every range is beyond the floor for every particle: the epoch carries no information
      return;
    }
    for (size_t i = 0; i < m_particles.size(); ++i) m_particles[i].log_w += opt.powFactor * ll[i];
    if (opt.adaptiveSampleSize) kldResample();
  }

 private:
  // KLD-sampling (Fox 2003): draw from the weighted set until the sample count reaches the bound for the number
  // of occupied position bins k: n = (k-1)/(2 eps) (1 - 2/(9(k-1)) + sqrt(2/(9(k-1))) z)^3.
  void kldResample() {
    const PfParams& P = owner_->p_;
    std::vector<double> logw(m_particles.size());
    for (size_t i = 0; i < m_particles.size(); ++i) logw[i] = m_particles[i].log_w;
    // Draws in batches of the current count M: MRPT 2.5's computeResampling fills a uniform-draw vector of
    // M + 1 entries and reads past it when asked for more than M + 1 indices (it can then loop forever).
    std::vector<size_t> draws;
    while (draws.size() < size_t(P.kld_max_particles)) {
      std::vector<size_t> batch;
      computeResampling(CParticleFilter::prMultinomial, logw, batch, 0);
      // multinomial draws come out sorted: shuffle (deterministically) so that the stopping rule below sees the
      // draws in random order.
      std::shuffle(batch.begin(), batch.end(), owner_->rng_);
      draws.insert(draws.end(), batch.begin(), batch.end());
    }
    draws.resize(size_t(P.kld_max_particles));
    std::set<std::tuple<long, long, long>> bins;
    std::vector<size_t> keep;
    for (size_t idx : draws) {
      const Vec3& p = m_particles[idx].d.p;
      bins.insert({long(std::floor(p.x() / P.kld_bin_m)), long(std::floor(p.y() / P.kld_bin_m)),
                   long(std::floor(p.z() / P.kld_bin_m))});
      keep.push_back(idx);
      const double k = double(bins.size());
      double need = double(P.kld_min_particles);
      if (k > 1) {
        const double a = 2.0 / (9.0 * (k - 1.0));
        need = std::max(need, (k - 1.0) / (2.0 * P.kld_epsilon) * std::pow(1.0 - a + std::sqrt(a) * P.kld_z, 3));
      }
      if (double(keep.size()) >= need) break;
    }
    performSubstitution(keep);
    for (auto& part : m_particles) part.log_w = 0.0;
    kld_resampled = true;
  }

  ParticleFilter* owner_;
};

ParticleFilter::ParticleFilter(const PfParams& p)
    : EpochFilterBase(p.input), p_(p), rao_blackwellized_(p.model == "rao_blackwellized"), rng_(p.seed) {
  const auto problems = p_.validate();
  if (!problems.empty()) {
    std::string msg = "invalid particle filter parameters:";
    for (const auto& s : problems) msg += "\n  - " + s;
    throw std::invalid_argument(msg);
  }
  cloud_ = std::make_unique<PfCloud>(this);
}

ParticleFilter::~ParticleFilter() = default;

void ParticleFilter::spread(const NavState& c, double sp, double sv, double sr, double sbg, double sba) {
  std::normal_distribution<double> N01(0.0, 1.0);
  auto nvec = [&]() { return Vec3(N01(rng_), N01(rng_), N01(rng_)); };
  Mat9 P0 = Mat9::Zero();
  P0.diagonal() << Vec3::Constant(sp * sp), Vec3::Constant(sv * sv), Vec3::Constant(sba * sba);
  for (auto& part : cloud_->m_particles) {
    part.d.R = c.pose.R_world_body * so3::Exp(sr * nvec());
    part.d.bg = c.bias.head<3>() + sbg * nvec();
    if (rao_blackwellized_) {  // the linear part is a Gaussian per particle: same mean, covariance P0
      part.d.p = c.pose.p_body_in_world;
      part.d.v = c.v_world;
      part.d.ba = c.bias.tail<3>();
      part.d.P = P0;
    } else {
      part.d.p = c.pose.p_body_in_world + sp * nvec();
      part.d.v = c.v_world + sv * nvec();
      part.d.ba = c.bias.tail<3>() + sba * nvec();
      part.d.P.setZero();
    }
    part.log_w = 0.0;
  }
}

void ParticleFilter::start(const NavState& x0) {
  cloud_->m_particles.resize(size_t(p_.particles));
  spread(x0, p_.init_pos_sigma_m, p_.init_vel_sigma_mps, p_.init_rot_sigma_rad, p_.init_bias_gyro_sigma,
         p_.init_bias_acc_sigma);
  mean_ = x0;
}

std::vector<double> ParticleFilter::weights() const {
  std::vector<double> w(cloud_->m_particles.size());
  double mx = -std::numeric_limits<double>::infinity();
  for (const auto& p : cloud_->m_particles) mx = std::max(mx, p.log_w);
  double sum = 0.0;
  for (size_t i = 0; i < w.size(); ++i) sum += (w[i] = std::exp(cloud_->m_particles[i].log_w - mx));
  for (auto& x : w) x /= sum;
  return w;
}

std::vector<PfParticle> ParticleFilter::particles() const {
  std::vector<PfParticle> out;
  for (const auto& p : cloud_->m_particles) out.push_back(p.d);
  return out;
}

size_t ParticleFilter::numParticles() const { return cloud_->m_particles.size(); }

NavState ParticleFilter::mean() const { return mean_; }

std::optional<NavState> ParticleFilter::advance(double t, const std::vector<ImuPiece>& imu,
                                                       const std::vector<RangeMeasurement>& ranges, std::string* status) {
  // The interval's IMU preintegrated once, linearised at the cloud's mean bias.
  backend::Preintegration pim(inputParams().imu, mean_.bias);
  for (const auto& s : imu) pim.integrate(s.gyro, s.acc, s.dt_s);
  cloud_->pim = &pim;
  cloud_->ranges = &ranges;

  CParticleFilter pf;
  pf.m_options.PF_algorithm = CParticleFilter::pfStandardProposal;
  pf.m_options.resamplingMethod = resamplingFromString(p_.resampling);
  pf.m_options.BETA = p_.beta;
  pf.m_options.powFactor = p_.pow_factor;
  pf.m_options.adaptiveSampleSize = p_.adaptive;
  pf.m_options.sampleSize = unsigned(p_.particles);
  pf.setVerbosityLevel(mrpt::system::LVL_ERROR);
  mrpt::random::getRandomGenerator().randomize(uint32_t(rng_() & 0xffffffffu));
  CParticleFilter::TParticleFilterStats stats;
  const size_t before = cloud_->m_particles.size();
  // executeOn: our prediction + weighting, normalisation, and (without adaptive sizing) MRPT's resampling when
  // ESS < BETA.
  pf.executeOn(*cloud_, nullptr, nullptr, &stats);
  cloud_->pim = nullptr;
  cloud_->ranges = nullptr;
  ++steps_;
  particle_count_sum_ += cloud_->m_particles.size();
  // Weighted mean: positions, velocities and biases averaged; attitude by the normalised weighted quaternion sum
  // (hemisphere-aligned to the first particle), adequate for a concentrated cloud.
  const std::vector<double> w = weights();
  NavState m;
  m.t_s = t;
  Vec3 p = Vec3::Zero(), v = Vec3::Zero(), bg = Vec3::Zero(), ba = Vec3::Zero();
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  const Quat q_ref(cloud_->m_particles.front().d.R);
  for (size_t i = 0; i < w.size(); ++i) {
    const auto& x = cloud_->m_particles[i].d;
    p += w[i] * x.p;
    v += w[i] * x.v;
    bg += w[i] * x.bg;
    ba += w[i] * x.ba;
    Quat qi(x.R);
    if (qi.dot(q_ref) < 0) qi.coeffs() *= -1.0;
    q += w[i] * qi.coeffs();
  }
  Quat qm;
  qm.coeffs() = q.normalized();
  m.pose = Pose3{qm.toRotationMatrix(), p};
  m.v_world = v;
  m.bias << bg, ba;
  mean_ = m;
  if (!ranges.empty()) {
    if (cloud_->collapsed) {
      ++collapses_;
      ++consecutive_collapses_;
      reject("pf_weight_collapse", "every range likelihood at the floor for every particle at t=" + std::to_string(t));
      *status = "collapse";
      if (consecutive_collapses_ >= p_.reinit_after_collapses) {
        ++reinits_;
        // Collapsed epochs carry no weight change, so the cloud has been dead-reckoning on the IMU since the last
        // informative epoch: its mean is the best guess unless the track is really lost. The epoch's
        // multilateration fix is used only when it lies within the re-initialisation gate of that mean, or when
        // a re-initialisation around the mean has already failed (consecutive_reinits_ > 0). Without this gate a
        // burst of biased ranges (all too long: a consistent but wrong fix, far above or below the stations'
        // plane) moved the cloud onto the outliers' fix and the filter never recovered.
        NavState c = mean_;
        const double grow = std::min(8.0, std::pow(2.0, consecutive_reinits_));
        MultilaterationParams mp;
        const auto fix = multilaterate(ranges, stations(), mean_.pose.p_body_in_world, mp);
        const double gate = 3.0 * grow * p_.reinit_pos_sigma_m;
        const bool use_fix = fix.ok && (consecutive_reinits_ > 0 || (fix.p - c.pose.p_body_in_world).norm() <= gate);
        if (use_fix) c.pose.p_body_in_world = fix.p;
        if (c.v_world.norm() > 3.0) c.v_world *= 3.0 / c.v_world.norm();  // a lost cloud's mean velocity is no guide
        ++consecutive_reinits_;
        reject("pf_reinitialized", std::string("cloud re-initialised around ") +
                                       (use_fix ? "the epoch's multilateration fix" : "its mean") +
                                       " at t=" + std::to_string(t));
        // Position and velocity are re-drawn around c; each particle keeps its own attitude and biases (the
        // collapsed epochs left the weights unchanged, so that diversity is still the filter's belief; re-drawing it
        // at the initial 0.01 rad made the re-initialised cloud drift away again on some seeds).
        std::normal_distribution<double> N01(0.0, 1.0);
        auto nvec = [&]() { return Vec3(N01(rng_), N01(rng_), N01(rng_)); };
        const double rp = grow * p_.reinit_pos_sigma_m, rv = grow * p_.reinit_vel_sigma_mps;
        for (auto& part : cloud_->m_particles) {
          if (rao_blackwellized_) {  // same mean, widened position / velocity covariance, decorrelated
            part.d.p = c.pose.p_body_in_world;
            part.d.v = c.v_world;
            const Mat3 Pbb = part.d.P.block<3, 3>(6, 6);
            part.d.P.setZero();
            part.d.P.diagonal().head<6>() << Vec3::Constant(rp * rp), Vec3::Constant(rv * rv);
            part.d.P.block<3, 3>(6, 6) = Pbb;
          } else {
            part.d.p = c.pose.p_body_in_world + rp * nvec();
            part.d.v = c.v_world + rv * nvec();
          }
          part.log_w = 0.0;
        }
        consecutive_collapses_ = 0;
        *status = "reinitialized";
      }
    } else {
      consecutive_collapses_ = 0;
      consecutive_reinits_ = 0;
      ++weighted_epochs_;
      ess_sum_ += stats.ESS_beforeResample;
      if (cloud_->kld_resampled || stats.ESS_beforeResample < p_.beta || cloud_->m_particles.size() != before)
        ++resamplings_;
    }
  }
  if (!p.allFinite()) reject("pf_nonfinite", "non-finite mean at t=" + std::to_string(t));
  return m;
}

std::map<std::string, double> ParticleFilter::diagnostics() const {
  return {{"particles_initial", double(p_.particles)},
          {"particles_mean", steps_ ? double(particle_count_sum_) / steps_ : double(p_.particles)},
          {"weighted_epochs", double(weighted_epochs_)},
          {"resamplings", double(resamplings_)},
          {"mean_ess_before_resample", weighted_epochs_ ? ess_sum_ / weighted_epochs_ : 0.0},
          {"weight_collapses", double(collapses_)},
          {"reinitializations", double(reinits_)},
          {"ranges_at_start_unused", double(ranges_at_start_)}};
}

MatX ParticleFilter::poseCovariance() const {
  const auto ps = particles();
  const auto w = weights();
  const NavState m = mean();
  Mat6 c = Mat6::Zero();
  for (size_t i = 0; i < ps.size(); ++i) {
    Vec6 d;
    d << so3::Log(m.pose.R_world_body.transpose() * ps[i].R), ps[i].p - m.pose.p_body_in_world;
    c += w[i] * d * d.transpose();
    c.block<3, 3>(3, 3) += w[i] * ps[i].P.block<3, 3>(0, 0);
  }
  return c;
}

Mat3 ParticleFilter::velocityCovariance() const {
  const auto ps = particles();
  const auto w = weights();
  const NavState m = mean();
  Mat3 cv = Mat3::Zero();
  for (size_t i = 0; i < ps.size(); ++i) {
    const Vec3 dv = ps[i].v - m.v_world;
    cv += w[i] * (dv * dv.transpose() + ps[i].P.block<3, 3>(3, 3));
  }
  return cv;
}

}  // namespace baseline
}  // namespace til
