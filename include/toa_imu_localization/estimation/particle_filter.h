/// @file particle_filter.h
/// @brief 3D IMU-driven particle filter on MRPT's particle-filter machinery (mrpt::bayes, MRPT 2.5).
///
/// Two particle models (`model`):
///  - rao_blackwellized (default): a marginalised particle filter (Schoen, Gustafsson, Nordlund, "Marginalized
///    particle filters for mixed linear/nonlinear state-space models", IEEE TSP 2005). Each particle samples the
///    attitude and the gyro bias, which make the model nonlinear, and carries a Gaussian (mean, 9x9 covariance)
///    over position, velocity and accelerometer bias, which are linear given the attitude: an EKF per particle.
///    The ranges update each particle's EKF (sequentially, relinearised after each range) and weigh the particle by
///    their marginal likelihood N(r; ||p - b||, u^T P_pp u + s^2), so position uncertainty is handled analytically
///    and the weights are far less peaked than a point-particle likelihood with centimetre sigmas.
///  - sir: the plain bootstrap filter over the full 16-D state (every component sampled, each particle a point).
/// Per epoch (the 10 Hz grid):
///  - propagation: the epoch's IMU samples are preintegrated once (backend::Preintegration, Forster et al. 2017)
///    and every particle is moved with its own bias (first-order bias correction, Forster eq. (44)); process noise:
///    white acceleration (world, density acc_noise; sir: sampled as an interval-constant acceleration,
///    rao_blackwellized: its covariance, Qpp = q dt^3/3, Qpv = q dt^2/2, Qvv = q dt), attitude noise (body, density
///    gyro_noise, optional heading noise yaw_noise), bias random walks, optional position jitter; the per-particle
///    EKF propagates with F = d(p_j, v_j, ba)/d(p_i, v_i, ba) = [I dt.I R_i.dP/dba; 0 I R_i.dV/dba; 0 0 I];
///  - weighting (epochs with ranges): log w += powFactor * sum_k max(-1/2 e_k^2 - 1/2 log S_k,
///    -1/2 floor^2 - 1/2 log S_k), e_k = (r_k - ||p - b_k||) / sqrt(S_k), S_k = u^T P_pp u + (sigma_k *
///    range_sigma_scale)^2 (sir: P = 0): the TOA Gaussian likelihood with each measurement's sigma and a
///    likelihood floor at `likelihood_floor_sigmas` (a robust Gaussian + uniform outlier mixture); a range beyond
///    the floor does not update that particle's EKF;
///  - resampling: mrpt::bayes::CParticleFilter::executeOn with MRPT's schemes (multinomial, residual, stratified,
///    systematic) when ESS < BETA, or, with adaptiveSampleSize, KLD-sampling (Fox, "Adapting the sample size in
///    particle filters through KLD-sampling", IJRR 2003) over a position grid, drawn with MRPT's computeResampling
///    in batches of the current particle count (MRPT 2.5's computeResampling reads past its uniform-draw vector,
///    and can loop forever, when asked for more indices than there are particles + 1).
/// MRPT API used (docs: https://docs.mrpt.org/reference/latest/group_mrpt_bayes_grp.html): a particle list type from
/// CParticleFilterData<T, VALUE> + CParticleFilterDataImpl (weights, ESS, substitution), our own override of
/// CParticleFilterCapable::prediction_and_update_pfStandardProposal, CParticleFilter::executeOn with the action and
/// observation passed through the filter object (MRPT's CActionCollection / CSensoryFrame live in mrpt-obs, which
/// this package does not link).
///
/// Weight collapse: when every range of an epoch is at the floor for every particle (all likelihoods "zero" after an
/// outlier or a lost track), the epoch is counted as pf_weight_collapse and carries no weight change; after
/// reinit_after_collapses consecutive collapses the cloud's positions and velocities are re-drawn with the reinit_*
/// spreads (counted as pf_reinitialized), each particle keeping its attitude and biases. Centre: the cloud's
/// (dead-reckoned) mean; this epoch's multilateration fix (>= 4 stations, well conditioned) only if it lies within
/// 3 re-init sigmas of that mean or a previous re-initialisation has already failed (a burst of biased ranges gives
/// a consistent but wrong fix). The spread doubles with each consecutive re-initialisation (up to 8x).
///
/// Determinism: propagation noise comes from the filter's own std::mt19937_64 (seed); MRPT's global generator,
/// used by its resampling, is re-seeded from that stream before each executeOn, so a run is a function of the seed
/// alone (not of other filters in the process).
#pragma once

#include <memory>
#include <random>

#include "toa_imu_localization/estimation/epoch_filter.h"

namespace til {
namespace baseline {

struct PfParams {
  EpochInputParams input;
  std::string model = "rao_blackwellized";  ///< rao_blackwellized | sir (see the file comment)
  int particles = 1000;                 ///< initial (and, without adaptive sizing, constant) particle count
  std::string resampling = "systematic";  ///< multinomial | residual | stratified | systematic (MRPT's schemes)
  double beta = 0.5;                    ///< resample when ESS (0..1) < beta (MRPT's BETA)
  double pow_factor = 1.0;              ///< MRPT's powFactor: log-likelihood multiplier
  bool adaptive = false;                ///< MRPT's adaptiveSampleSize: KLD-sampling every weighted epoch
  double kld_bin_m = 0.1;               ///< KLD grid (position) [m]
  double kld_epsilon = 0.05, kld_z = 2.326;  ///< KLD error bound and upper (1 - delta) normal quantile (delta 0.01)
  int kld_min_particles = 200, kld_max_particles = 5000;
  // Process noise densities.
  double acc_noise = 0.3;               ///< white acceleration, horizontal (world x, y) [m/s^2/sqrt(Hz)] (tuned,
                                        ///< docs/baselines.md)
  double acc_noise_z = -1.0;            ///< white acceleration, vertical [m/s^2/sqrt(Hz)] (< 0: acc_noise); the
                                        ///< ranges constrain z weakly (stations and drone nearly coplanar)
  double gyro_noise = 0.05;             ///< attitude noise, body frame (tilts and yaw) [rad/s/sqrt(Hz)]: far above
                                        ///< the sensor's density, it gives the cloud the attitude diversity to follow
                                        ///< gyro-bias drift (tuned, docs/baselines.md)
  double yaw_noise = 0.0;               ///< extra heading noise about world z [rad/s/sqrt(Hz)]: ranges see no
                                        ///< heading, so the cloud needs heading diversity to follow gyro-bias drift
                                        ///< (tilt noise would leak gravity into the velocity)
  double acc_bias_rw = 3e-3;            ///< [m/s^3/sqrt(Hz)]
  double gyro_bias_rw = 2e-4;           ///< [rad/s^2/sqrt(Hz)]
  double pos_jitter = 0.0;              ///< extra position random walk [m/sqrt(s)]
  double range_sigma_scale = 3.0;       ///< likelihood sigma = measurement sigma x this (tuned)
  double likelihood_floor_sigmas = 5.0; ///< per-range log-likelihood floor at -floor^2/2
  // Initial spread around x0 (standard deviations) and the re-initialisation spread.
  double init_pos_sigma_m = 0.01, init_vel_sigma_mps = 0.01, init_rot_sigma_rad = 0.01;
  double init_bias_gyro_sigma = 0.05, init_bias_acc_sigma = 0.1;
  double reinit_pos_sigma_m = 0.5, reinit_vel_sigma_mps = 0.3;
  int reinit_after_collapses = 3;
  std::uint64_t seed = 1;
  std::vector<std::string> validate() const;
  ParamTable table();
};

struct PfParticle {
  Vec3 p = Vec3::Zero(), v = Vec3::Zero();  ///< rao_blackwellized: the means of the particle's EKF
  Mat3 R = Mat3::Identity();
  Vec3 bg = Vec3::Zero(), ba = Vec3::Zero();  ///< ba: rao_blackwellized, the EKF mean
  Mat9 P = Mat9::Zero();  ///< covariance of [p, v, ba] (rao_blackwellized; zero for sir)
};

class PfCloud;  // the MRPT-capable particle set (particle_filter.cpp)

class ParticleFilter : public EpochFilterBase {
 public:
  explicit ParticleFilter(const PfParams& p);
  ~ParticleFilter() override;
  std::string name() const override { return "pf"; }
  /// TOA / RTT ranges and TDOA range differences (the likelihood of each at a particle's position).
  MeasurementTypeSet acceptedTypes() const override { return kRangeTypes | measurementTypeBit(MeasurementType::kTdoa); }
  std::map<std::string, double> diagnostics() const override;
  /// MRPT's resampling draws from its process-wide random generator (mrpt::random::getRandomGenerator).
  bool stepsConcurrently() const override { return false; }
  /// Current particles and their normalised linear weights (for the ROS node's PoseArray and the tests).
  std::vector<PfParticle> particles() const;
  std::vector<double> weights() const;
  NavState mean() const;
  size_t numParticles() const;
  /// Weighted particle spread about the weighted mean, attitude deviations Log(R_mean^T R_i) (body frame, the
  /// graph's tangent convention), plus the weighted mean of the particles' own covariances (rao_blackwellized; law
  /// of total covariance). poseCovariance: 6x6 in [dtheta_body, dp_world].
  MatX poseCovariance() const override;
  Mat3 velocityCovariance() const override;

 protected:
  void start(const NavState& x0) override;
  std::optional<NavState> advance(double t, const std::vector<ImuPiece>& imu,
                                         const std::vector<RangeMeasurement>& ranges, std::string* status) override;

 private:
  friend class PfCloud;
  void spread(const NavState& c, double sp, double sv, double sr, double sbg, double sba);
  PfParams p_;
  bool rao_blackwellized_;
  std::unique_ptr<PfCloud> cloud_;
  std::mt19937_64 rng_;
  NavState mean_;
  int consecutive_collapses_ = 0, consecutive_reinits_ = 0;
  size_t weighted_epochs_ = 0, resamplings_ = 0, collapses_ = 0, reinits_ = 0;
  double ess_sum_ = 0.0;
  size_t particle_count_sum_ = 0, steps_ = 0;
};

}  // namespace baseline
}  // namespace til
