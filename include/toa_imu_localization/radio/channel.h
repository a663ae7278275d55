/// @file channel.h
/// @brief Spatially consistent tapped-delay multipath channel of one BS link, in the spirit of 3GPP TR 38.901
/// §7.5 (fast-fading model, steps 3-6) and §7.6.3 (spatial consistency), parameterised by the QuaDRiGa scenario
/// tables (QuaDRiGa_Industrial_LOS, 3GPP_38.901_Indoor_LOS, mmMAGIC_Indoor_LOS; docs/radio.md).
///
/// Model (per BS link, per seed):
///  - Large-scale parameters: log10(DS/s) ~ N(mu_DS, sigma_DS), K [dB] ~ N(mu_K, sigma_K), with
///    mu = a + b log10(f_GHz + f0) + c log10(h_BS) (TR 38.901 Table 7.5-6 form), correlation rho(DS, K). Each is a
///    Gaussian random field over the receiver position: i.i.d. N(0,1) values on a cubic grid with spacing = the
///    decorrelation distance, trilinearly blended and renormalised to unit variance (continuous along the track).
///  - Clusters (drawn once per link): U_n ~ U(0,1], Z_n ~ N(0, zeta^2); excess delay
///    tau_n = -r_tau DS ln U_n, sorted and shifted so that tau_1 = 0 (slot 1 is the LOS path in the QuaDRiGa
///    convention, los_is_first_path; an NLOS cluster sharing the LOS delay in TR 38.901's), divided by
///    C_tau = 0.7705 - 0.0433 K + 0.0002 K^2 + 0.000017 K^3 (LOS, TR 38.901 eq. 7.5-3), capped at
///    max_excess_delay; powers P_n ~ exp(-tau_n (r_tau - 1) / (r_tau DS)) 10^(-Z_n/10) (eq. 7.5-5), normalised to
///    1 / (K_R + 1); the LOS tap at tau_0 = d / c gets K_R / (K_R + 1) (eq. 7.5-8).
///  - Small scale: each cluster is a sum of M equal-power sub-paths with i.i.d. isotropic arrival directions u
///    and phases phi; the sub-path gain at receiver position p is exp(j (phi - 2 pi u.p / lambda)), so the gain
///    evolves consistently with motion and carries the Doppler exp(-j 2 pi u.v t / lambda) between PRS symbols.
///    The LOS tap has the carrier phase -2 pi d(p) / lambda, whose rate is the radial-velocity Doppler.
///  - H_l(f_k) = sum_n g_{n,l} exp(-j 2 pi f_k (tau_0 + tau_n)) on the subcarriers of PRS symbol l (baseband f_k);
///    inter-carrier interference from Doppler is neglected (f_D / SCS < 1e-3).
/// With multipath off, only the LOS tap remains, with unit power.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toa_imu_localization/common/types.h"
#include "toa_imu_localization/radio/prs.h"
#include "toa_imu_localization/radio/rng.h"

namespace til::radio {

/// Statistical channel parameters of a scenario (keys of config/scenarios/*.yaml; defaults: mmMAGIC_Indoor_LOS).
struct ChannelParams {
  double carrier_ghz = 78.0;       ///< carrier frequency f [GHz]
  bool multipath = true;           ///< false: single LOS tap of unit power
  // log10(DS / 1 s) mean = ds_mu_a + ds_mu_b log10(f + ds_freq_offset_ghz) + ds_mu_c log10(h_BS / 1 m)
  double ds_mu_a = -7.7604, ds_mu_b = -0.1246, ds_mu_c = 0.0, ds_freq_offset_ghz = 0.0;
  // log10(DS) std = ds_sigma_a + ds_sigma_b log10(f)
  double ds_sigma_a = -0.0714, ds_sigma_b = 0.0855;
  // K-factor [dB] mean = kf_mu_a + kf_mu_b log10(f) + kf_mu_c log10(h_BS); std = kf_sigma_a + kf_sigma_b log10(f)
  double kf_mu_a = 5.32, kf_mu_b = 4.78, kf_mu_c = 0.0;
  double kf_sigma_a = 2.41, kf_sigma_b = 1.75;
  double rho_ds_kf = -0.5;         ///< correlation of log DS and K [-]
  int num_clusters = 6;            ///< paths drawn per link (with los_is_first_path: LOS + num_clusters - 1 NLOS)
  /// true (QuaDRiGa convention): the LOS path takes the zero-delay slot of the sorted delays, every NLOS cluster
  /// has a positive excess delay. false (TR 38.901 §7.5 step 5): num_clusters NLOS clusters, the first at zero
  /// excess delay together with the LOS ray (Ricean fading of the first tap).
  bool los_is_first_path = true;
  int num_subpaths = 10;           ///< sub-paths per cluster
  double r_tau = 4.7;              ///< delay scaling [-]
  double zeta_db = 6.4;            ///< per-cluster shadowing std [dB]
  double ds_decorrelation_m = 10.0;  ///< decorrelation distance of DS [m]
  double kf_decorrelation_m = 5.0;   ///< decorrelation distance of K [m]
  double max_excess_delay_ns = 250.0;  ///< cap on cluster excess delays [ns]
  /// Clusters whose power share is below this [dB re the total] are left out (they stay far below the detection
  /// threshold; saves their frequency response). Default -1000: every cluster is kept.
  double min_path_power_db = -1000.0;
  // --- NLOS parameter set (a blocked link; TR 38.901 Table 7.5-6 NLOS columns) ---
  /// true: no K-factor; num_clusters NLOS clusters, the first at zero excess delay after an extra delay
  /// Delta tau (§7.6.9: log10(Delta tau / s) ~ N(excess_delay_lg_mu, excess_delay_lg_sigma)), plus an optional
  /// direct path at d / c attenuated by the obstacles' penetration loss.
  bool nlos = false;
  double excess_delay_lg_mu = -8.6, excess_delay_lg_sigma = 0.1;
  std::vector<std::string> validate() const;
  double wavelengthM() const { return til::kSpeedOfLight / (carrier_ghz * 1e9); }
};

/// One propagation path at an epoch: absolute delay and complex gain on each PRS symbol (l - l_start).
struct ChannelPath {
  double delay_s = 0.0;
  std::vector<cd> gain_per_symbol;
};

/// The multipath channel of one BS -> receiver link. Pure function of (params, BS, seed, receiver state).
class MultipathChannel {
 public:
  MultipathChannel(const ChannelParams& params, const PrsConfig& prs, const Vec3& p_bs_in_world, int bs_id,
                   std::uint64_t seed);
  /// The same with explicit random streams (the NLOS channel of a link uses its own).
  MultipathChannel(const ChannelParams& params, const PrsConfig& prs, const Vec3& p_bs_in_world, int bs_id,
                   std::uint64_t seed, Stream cluster_stream, Stream lsp_stream);

  /// Delay spread [s] and K-factor [dB] at receiver position p (the spatially consistent fields).
  void largeScaleAt(const Vec3& p_rx_in_world, double& ds_s, double& k_db) const;
  /// The paths at receiver position p, velocity v (t_l = l * symbol duration from the first PRS symbol).
  std::vector<ChannelPath> paths(const Vec3& p_rx_in_world, const Vec3& v_rx_in_world) const;
  /// NLOS channel (params.nlos): the paths with a direct path attenuated by direct_path_loss_db relative to the
  /// total cluster power (no direct path if it is infinite or above 60 dB).
  std::vector<ChannelPath> nlosPaths(const Vec3& p_rx_in_world, const Vec3& v_rx_in_world, double direct_path_loss_db) const;
  /// H on every carried subcarrier of `grid` (index = subcarrier 0..num_sc-1; 0 where not carried).
  void frequencyResponse(const PrsGrid& grid, const std::vector<ChannelPath>& paths, std::vector<cd>& H) const;

 private:
  ChannelParams p_;
  PrsConfig prs_;
  Vec3 p_bs_;
  double h_bs_m_;
  std::uint64_t lsp_seed_;
  // Per cluster: -ln U_n (sorted ascending), shadowing factor 10^(-Z_n/10); per sub-path: direction and phase.
  std::vector<double> neg_log_u_;
  std::vector<double> shadow_;
  std::vector<Vec3> sub_dir_;
  std::vector<double> sub_phase_;
  double field(const Vec3& p, double spacing_m, std::uint64_t which) const;
};

}  // namespace til::radio
