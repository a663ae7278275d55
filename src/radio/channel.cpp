// Tapped-delay multipath channel: TR 38.901 §7.5 steps 5-6 (cluster delays and powers), §7.6.3 (spatial
// consistency, here by random fields over the receiver position); see channel.h for the full model.
#include "toa_imu_localization/radio/channel.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "toa_imu_localization/radio/propagation.h"
#include "toa_imu_localization/radio/rng.h"

namespace til::radio {

std::vector<std::string> ChannelParams::validate() const {
  std::vector<std::string> p;
  auto finite = [&](double v, const char* name) {
    if (!std::isfinite(v)) p.push_back(std::string(name) + " is not finite");
  };
  finite(ds_mu_a, "ds_mu_a"); finite(ds_mu_b, "ds_mu_b"); finite(ds_mu_c, "ds_mu_c");
  finite(ds_sigma_a, "ds_sigma_a"); finite(ds_sigma_b, "ds_sigma_b");
  finite(kf_mu_a, "kf_mu_a"); finite(kf_mu_b, "kf_mu_b"); finite(kf_mu_c, "kf_mu_c");
  finite(kf_sigma_a, "kf_sigma_a"); finite(kf_sigma_b, "kf_sigma_b");
  if (!(carrier_ghz > 0.0 && carrier_ghz < 300.0)) p.push_back("carrier_ghz = " + std::to_string(carrier_ghz) + ": must be in (0, 300) GHz");
  if (!(ds_freq_offset_ghz >= 0.0)) p.push_back("ds_freq_offset_ghz must be >= 0");
  if (carrier_ghz > 0 && !(ds_sigma_a + ds_sigma_b * std::log10(carrier_ghz) >= 0.0))
    p.push_back("ds_sigma_a/ds_sigma_b give a negative log10(DS) std at this carrier");
  if (carrier_ghz > 0 && !(kf_sigma_a + kf_sigma_b * std::log10(carrier_ghz) >= 0.0))
    p.push_back("kf_sigma_a/kf_sigma_b give a negative K-factor std at this carrier");
  if (!(rho_ds_kf >= -1.0 && rho_ds_kf <= 1.0)) p.push_back("rho_ds_kf must be in [-1, 1]");
  if (num_clusters < (los_is_first_path ? 2 : 1) || num_clusters > 100) p.push_back("num_clusters = " + std::to_string(num_clusters) + ": must be in 1..100 (2..100 with los_is_first_path)");
  if (num_subpaths < 1 || num_subpaths > 100) p.push_back("num_subpaths = " + std::to_string(num_subpaths) + ": must be in 1..100");
  if (!(r_tau > 1.0)) p.push_back("r_tau must be > 1");
  if (!(zeta_db >= 0.0)) p.push_back("zeta_db must be >= 0 dB");
  if (!(ds_decorrelation_m > 0.0)) p.push_back("ds_decorrelation_m must be > 0 m");
  if (!(kf_decorrelation_m > 0.0)) p.push_back("kf_decorrelation_m must be > 0 m");
  if (!(max_excess_delay_ns > 0.0)) p.push_back("max_excess_delay_ns must be > 0 ns");
  if (!(min_path_power_db <= 0.0)) p.push_back("min_path_power_db = " + std::to_string(min_path_power_db) + ": must be <= 0 dB");
  if (nlos && !(std::isfinite(excess_delay_lg_mu) && excess_delay_lg_mu < -5.0))
    p.push_back("nlos_excess_delay_lg_mu = " + std::to_string(excess_delay_lg_mu) + ": must be finite and < -5 (log10 of seconds)");
  if (nlos && !(excess_delay_lg_sigma >= 0.0 && excess_delay_lg_sigma < 2.0))
    p.push_back("nlos_excess_delay_lg_sigma must be in [0, 2)");
  return p;
}

MultipathChannel::MultipathChannel(const ChannelParams& params, const PrsConfig& prs, const Vec3& p_bs_in_world,
                                   int bs_id, std::uint64_t seed)
    : MultipathChannel(params, prs, p_bs_in_world, bs_id, seed, Stream::kChannelClusters, Stream::kChannelLspField) {}

MultipathChannel::MultipathChannel(const ChannelParams& params, const PrsConfig& prs, const Vec3& p_bs_in_world,
                                   int bs_id, std::uint64_t seed, Stream cluster_stream, Stream lsp_stream)
    : p_(params), prs_(prs), p_bs_(p_bs_in_world), h_bs_m_(std::max(p_bs_in_world.z(), 0.1)),
      lsp_seed_(streamSeed(seed, bs_id, lsp_stream)) {
  RandomStream rs(streamSeed(seed, bs_id, cluster_stream));
  const int n = p_.num_clusters, m = p_.num_subpaths;
  neg_log_u_.resize(n);
  shadow_.resize(n);
  for (int i = 0; i < n; ++i) neg_log_u_[i] = -std::log(rs.uniformPositive());
  for (int i = 0; i < n; ++i) shadow_[i] = std::pow(10.0, -p_.zeta_db * rs.normal() / 10.0);
  // Sort clusters by delay, keeping each cluster's shadowing with it.
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return neg_log_u_[a] < neg_log_u_[b]; });
  std::vector<double> u2(n), s2(n);
  for (int i = 0; i < n; ++i) u2[i] = neg_log_u_[order[i]], s2[i] = shadow_[order[i]];
  neg_log_u_ = u2;
  shadow_ = s2;
  sub_dir_.resize(n * m);
  sub_phase_.resize(n * m);
  for (int i = 0; i < n * m; ++i) {
    const double z = 2.0 * rs.uniform() - 1.0, az = 2.0 * M_PI * rs.uniform();
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    sub_dir_[i] = Vec3(r * std::cos(az), r * std::sin(az), z);
    sub_phase_[i] = 2.0 * M_PI * rs.uniform();
  }
}

double MultipathChannel::field(const Vec3& p, double spacing_m, std::uint64_t which) const {
  return gaussianField(lsp_seed_, p, spacing_m, which);
}

void MultipathChannel::largeScaleAt(const Vec3& p, double& ds_s, double& k_db) const {
  const double lf = std::log10(p_.carrier_ghz), lh = std::log10(h_bs_m_);
  const double mu_ds = p_.ds_mu_a + p_.ds_mu_b * std::log10(p_.carrier_ghz + p_.ds_freq_offset_ghz) + p_.ds_mu_c * lh;
  const double sd_ds = p_.ds_sigma_a + p_.ds_sigma_b * lf;
  const double mu_k = p_.kf_mu_a + p_.kf_mu_b * lf + p_.kf_mu_c * lh;
  const double sd_k = p_.kf_sigma_a + p_.kf_sigma_b * lf;
  const double g_ds = field(p, p_.ds_decorrelation_m, 0);
  const double g_k = p_.rho_ds_kf * g_ds + std::sqrt(1.0 - p_.rho_ds_kf * p_.rho_ds_kf) * field(p, p_.kf_decorrelation_m, 1);
  ds_s = std::pow(10.0, mu_ds + sd_ds * g_ds);
  k_db = mu_k + sd_k * g_k;
}

std::vector<ChannelPath> MultipathChannel::paths(const Vec3& p, const Vec3& v) const {
  const int L = prs_.comb_size;  // symbols combined by the receiver (one comb cycle)
  const double lambda = p_.wavelengthM(), ts = prs_.symbolDurationS();
  std::vector<ChannelPath> out;
  const double d = (p - p_bs_).norm();
  double k_lin = 1e300;  // LOS only
  double ds = 0.0, k_db = 0.0;
  if (p_.multipath) {
    largeScaleAt(p, ds, k_db);
    k_lin = std::pow(10.0, k_db / 10.0);
  }
  ChannelPath los;
  los.delay_s = d / til::kSpeedOfLight;
  const double a_los = p_.multipath ? std::sqrt(k_lin / (k_lin + 1.0)) : 1.0;
  for (int l = 0; l < L; ++l) {
    const double dl = (p + v * (l * ts) - p_bs_).norm();
    los.gain_per_symbol.push_back(std::polar(a_los, -2.0 * M_PI * dl / lambda));
  }
  out.push_back(std::move(los));
  if (!p_.multipath) return out;

  const int n = p_.num_clusters, m = p_.num_subpaths;
  // TR 38.901 eq. 7.5-3: LOS delay scaling; fitted for moderate K, so K is clamped to [-10, 20] dB here.
  const double kc = std::clamp(k_db, -10.0, 20.0);
  const double c_tau = 0.7705 - 0.0433 * kc + 0.0002 * kc * kc + 0.000017 * kc * kc * kc;
  std::vector<double> tau(n), pw(n);
  double psum = 0.0;
  const int first = p_.los_is_first_path ? 1 : 0;
  for (int i = 0; i < first; ++i) pw[i] = 0.0;
  for (int i = first; i < n; ++i) {
    const double t_unscaled = p_.r_tau * ds * (neg_log_u_[i] - neg_log_u_[0]);
    tau[i] = t_unscaled / c_tau;
    pw[i] = (tau[i] <= p_.max_excess_delay_ns * 1e-9)
                ? std::exp(-t_unscaled * (p_.r_tau - 1.0) / (p_.r_tau * ds)) * shadow_[i]
                : 0.0;
    psum += pw[i];
  }
  if (!(psum > 0.0)) return out;  // every NLOS cluster beyond the cap (or none): LOS only
  const double min_share = std::pow(10.0, p_.min_path_power_db / 10.0);
  for (int i = first; i < n; ++i) {
    if (pw[i] <= 0.0) continue;
    if (pw[i] / psum / (k_lin + 1.0) < min_share) continue;
    ChannelPath cp;
    cp.delay_s = los.delay_s + tau[i];
    const double a = std::sqrt(pw[i] / psum / (k_lin + 1.0) / m);
    cp.gain_per_symbol.assign(L, cd(0.0, 0.0));
    for (int j = 0; j < m; ++j) {
      const Vec3& u = sub_dir_[i * m + j];
      const double ph0 = sub_phase_[i * m + j] - 2.0 * M_PI * u.dot(p) / lambda;
      const double dph = -2.0 * M_PI * u.dot(v) * ts / lambda;
      for (int l = 0; l < L; ++l) cp.gain_per_symbol[l] += std::polar(a, ph0 + dph * l);
    }
    out.push_back(std::move(cp));
  }
  return out;
}

void MultipathChannel::frequencyResponse(const PrsGrid& grid, const std::vector<ChannelPath>& paths,
                                         std::vector<cd>& H) const {
  // Symbol by symbol, subcarrier-major with the paths innermost: H[k] stays in registers. Every subcarrier is
  // carried by one symbol of the comb cycle and the paths are summed in path order, so the result is the same,
  // bit for bit, as accumulating one path at a time.
  const int num_sc = grid.num_subcarriers, K = prs_.comb_size;
  const double scs = prs_.scs_khz * 1e3;
  const size_t P = paths.size();
  H.assign(num_sc, cd(0.0, 0.0));
  std::vector<double> w(P);
  std::vector<cd> step(P), ph(P);
  for (size_t q = 0; q < P; ++q) {
    w[q] = -2.0 * M_PI * paths[q].delay_s * scs;  // phase per subcarrier step
    step[q] = std::polar(1.0, w[q] * K);
  }
  for (int l = 0; l < static_cast<int>(grid.subcarriers_of_symbol.size()); ++l) {
    const auto& ks = grid.subcarriers_of_symbol[l];
    if (ks.empty()) continue;
    for (size_t q = 0; q < P; ++q) ph[q] = std::polar(1.0, w[q] * (ks.front() - num_sc / 2)) * paths[q].gain_per_symbol[l];
    for (int k : ks) {  // ks is the arithmetic progression k0, k0 + K, ...
      cd acc = H[k];
      for (size_t q = 0; q < P; ++q) {
        acc += ph[q];
        ph[q] *= step[q];
      }
      H[k] = acc;
    }
  }
}

std::vector<ChannelPath> MultipathChannel::nlosPaths(const Vec3& p, const Vec3& v, double direct_db) const {
  const int L = prs_.comb_size;
  const double lambda = p_.wavelengthM(), ts = prs_.symbolDurationS();
  const double d = (p - p_bs_).norm();
  double ds = 0.0, k_db = 0.0;
  largeScaleAt(p, ds, k_db);  // K is not used in NLOS
  // Extra delay of the first cluster (TR 38.901 §7.6.9), a spatially consistent log-normal; clamped so that the
  // clusters stay within max_excess_delay.
  const double cap = p_.max_excess_delay_ns * 1e-9;
  const double dtau = std::min(std::pow(10.0, p_.excess_delay_lg_mu + p_.excess_delay_lg_sigma *
                                                  field(p, p_.ds_decorrelation_m, 1)), 0.5 * cap);
  const bool direct = std::isfinite(direct_db) && direct_db <= 60.0;
  const double a_direct = direct ? std::pow(10.0, -direct_db / 10.0) : 0.0;
  std::vector<ChannelPath> out;
  if (direct) {
    ChannelPath dp;
    dp.delay_s = d / til::kSpeedOfLight;
    const double amp = std::sqrt(a_direct / (1.0 + a_direct));
    for (int l = 0; l < L; ++l) {
      const double dl = (p + v * (l * ts) - p_bs_).norm();
      dp.gain_per_symbol.push_back(std::polar(amp, -2.0 * M_PI * dl / lambda));
    }
    out.push_back(std::move(dp));
  }
  const int n = p_.num_clusters, m = p_.num_subpaths;
  std::vector<double> tau(n), pw(n);
  double psum = 0.0;
  for (int i = 0; i < n; ++i) {
    tau[i] = p_.r_tau * ds * (neg_log_u_[i] - neg_log_u_[0]);  // TR 38.901 eq. 7.5-1/7.5-2 (NLOS: no C_tau)
    pw[i] = (dtau + tau[i] <= cap) ? std::exp(-tau[i] * (p_.r_tau - 1.0) / (p_.r_tau * ds)) * shadow_[i] : 0.0;
    psum += pw[i];
  }
  const double min_share = std::pow(10.0, p_.min_path_power_db / 10.0);
  for (int i = 0; i < n; ++i) {
    if (pw[i] <= 0.0) continue;
    if (pw[i] / psum / (1.0 + a_direct) < min_share) continue;
    ChannelPath cp;
    cp.delay_s = d / til::kSpeedOfLight + dtau + tau[i];
    const double a = std::sqrt(pw[i] / psum / (1.0 + a_direct) / m);
    cp.gain_per_symbol.assign(L, cd(0.0, 0.0));
    for (int j = 0; j < m; ++j) {
      const Vec3& u = sub_dir_[i * m + j];
      const double ph0 = sub_phase_[i * m + j] - 2.0 * M_PI * u.dot(p) / lambda;
      const double dph = -2.0 * M_PI * u.dot(v) * ts / lambda;
      // Two sincos per sub-path, then a rotation per symbol (the Doppler phase is linear in l).
      cd g = std::polar(a, ph0);
      const cd rot = std::polar(1.0, dph);
      for (int l = 0; l < L; ++l, g *= rot) cp.gain_per_symbol[l] += g;
    }
    out.push_back(std::move(cp));
  }
  return out;
}

}  // namespace til::radio
