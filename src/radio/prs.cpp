// DL-PRS generation and mapping, TS 38.211 V16 §5.2.1, §7.4.1.7.2, §7.4.1.7.3; OFDM per §5.3.1.
#include "toa_imu_localization/radio/prs.h"

#include <fftw3.h>

#include <cmath>
#include <stdexcept>

#include "toa_imu_localization/common/types.h"

namespace til::radio {

int PrsConfig::mu() const {
  for (int m = 0; m <= 4; ++m)
    if (std::abs(scs_khz - 15.0 * (1 << m)) < 1e-9) return m;
  return -1;
}

double PrsConfig::sampleSpacingM() const { return til::kSpeedOfLight / sampleRateHz(); }

std::vector<std::string> PrsConfig::validate() const {
  std::vector<std::string> p;
  auto in = [](int v, std::initializer_list<int> set) {
    for (int s : set)
      if (v == s) return true;
    return false;
  };
  if (mu() < 0) p.push_back("scs_khz = " + std::to_string(scs_khz) + ": must be 15, 30, 60, 120 or 240 kHz");
  if (fft_size < 128 || (fft_size & (fft_size - 1)) != 0)
    p.push_back("fft_size = " + std::to_string(fft_size) + ": must be a power of two >= 128");
  if (num_rb < 1 || num_rb > 275)
    p.push_back("num_rb = " + std::to_string(num_rb) + ": must be in 1..275 (TS 38.101 maximum transmission bandwidth)");
  else if (12 * num_rb > fft_size)
    p.push_back("num_rb = " + std::to_string(num_rb) + ": " + std::to_string(12 * num_rb) +
                " subcarriers do not fit in fft_size = " + std::to_string(fft_size));
  if (!in(comb_size, {2, 4, 6, 12}))
    p.push_back("comb_size = " + std::to_string(comb_size) + ": must be 2, 4, 6 or 12 (TS 38.211 §7.4.1.7.3)");
  if (!in(num_symbols, {2, 4, 6, 12}))
    p.push_back("num_symbols = " + std::to_string(num_symbols) + ": L_PRS must be 2, 4, 6 or 12 (TS 38.211 §7.4.1.7.3)");
  else if (in(comb_size, {2, 4, 6, 12}) && (num_symbols < comb_size || num_symbols % comb_size != 0))
    p.push_back("num_symbols = " + std::to_string(num_symbols) + " with comb_size = " + std::to_string(comb_size) +
                ": disallowed combination, L_PRS must be a multiple of K_comb and >= K_comb (with fewer symbols "
                "than the comb the delay profile aliases)");
  if (start_symbol < 0 || start_symbol + num_symbols > 14)
    p.push_back("start_symbol = " + std::to_string(start_symbol) + ": l_start + num_symbols must be <= 14");
  if (mu() >= 0 && (slot < 0 || slot >= 10 * (1 << mu())))
    p.push_back("slot = " + std::to_string(slot) + ": must be in 0.." + std::to_string(10 * (1 << mu()) - 1));
  return p;
}

int prsKPrime(int comb_size, int l_rel) {
  // TS 38.211 Table 7.4.1.7.3-1, symbol number within the DL-PRS resource l - l_start.
  static const int k2[] = {0, 1};
  static const int k4[] = {0, 2, 1, 3};
  static const int k6[] = {0, 3, 1, 4, 2, 5};
  static const int k12[] = {0, 6, 3, 9, 1, 7, 4, 10, 2, 8, 5, 11};
  if (l_rel < 0) return -1;
  switch (comb_size) {
    case 2: return k2[l_rel % 2];
    case 4: return k4[l_rel % 4];
    case 6: return k6[l_rel % 6];
    case 12: return k12[l_rel % 12];
    default: return -1;
  }
}

std::vector<std::uint8_t> goldSequence(std::uint32_t c_init, int n) {
  // TS 38.211 §5.2.1: x1(0)=1, x1(1..30)=0; x2(i) = bit i of c_init; Nc = 1600.
  constexpr int kNc = 1600;
  const int len = kNc + n + 31;
  std::vector<std::uint8_t> x1(len, 0), x2(len, 0);
  x1[0] = 1;
  for (int i = 0; i < 31; ++i) x2[i] = (c_init >> i) & 1u;
  for (int i = 0; i + 31 < len; ++i) {
    x1[i + 31] = x1[i + 3] ^ x1[i];
    x2[i + 31] = x2[i + 3] ^ x2[i + 2] ^ x2[i + 1] ^ x2[i];
  }
  std::vector<std::uint8_t> c(n);
  for (int i = 0; i < n; ++i) c[i] = x1[i + kNc] ^ x2[i + kNc];
  return c;
}

std::uint32_t prsCinit(int n_id, int n_slot, int l, int n_symb_slot) {
  const std::uint64_t hi = static_cast<std::uint64_t>(n_id / 1024) << 22;
  const std::uint64_t mid = (static_cast<std::uint64_t>(n_symb_slot * n_slot + l + 1) *
                             static_cast<std::uint64_t>(2 * (n_id % 1024) + 1)) << 10;
  return static_cast<std::uint32_t>((hi + mid + static_cast<std::uint64_t>(n_id % 1024)) % (1ULL << 31));
}

std::vector<cd> prsSequence(std::uint32_t c_init, int n) {
  const auto c = goldSequence(c_init, 2 * n);
  const double s = 1.0 / std::sqrt(2.0);
  std::vector<cd> r(n);
  for (int m = 0; m < n; ++m) r[m] = cd((1.0 - 2.0 * c[2 * m]) * s, (1.0 - 2.0 * c[2 * m + 1]) * s);
  return r;
}

PrsGrid buildPrsGrid(const PrsConfig& cfg, int n_id, int comb_offset) {
  const auto problems = cfg.validate();
  if (!problems.empty()) throw std::invalid_argument("invalid PRS configuration: " + problems.front());
  if (n_id < 0 || n_id > 4095) throw std::invalid_argument("prs_id = " + std::to_string(n_id) + ": must be in 0..4095");
  if (comb_offset < 0 || comb_offset >= cfg.comb_size)
    throw std::invalid_argument("comb_offset = " + std::to_string(comb_offset) + ": must be in 0..comb_size-1");
  PrsGrid g;
  g.num_subcarriers = cfg.numSubcarriers();
  g.symbol_of_subcarrier.assign(g.num_subcarriers, -1);
  g.value.assign(g.num_subcarriers, cd(0.0, 0.0));
  // One comb cycle (K_comb symbols) covers every subcarrier once; further cycles repeat it with other sequences
  // and would add energy but no new subcarriers. The correlator combines one comb cycle.
  const int used = cfg.comb_size;
  g.subcarriers_of_symbol.assign(used, {});
  const int per_symbol = g.num_subcarriers / cfg.comb_size;
  for (int lr = 0; lr < used; ++lr) {
    const int l = cfg.start_symbol + lr;
    const auto r = prsSequence(prsCinit(n_id, cfg.slot, l), per_symbol + 1);
    const int shift = (comb_offset + prsKPrime(cfg.comb_size, lr)) % cfg.comb_size;
    for (int m = 0;; ++m) {
      const int k = cfg.comb_size * m + shift;
      if (k >= g.num_subcarriers) break;
      g.symbol_of_subcarrier[k] = lr;
      g.value[k] = r[m];
      g.subcarriers_of_symbol[lr].push_back(k);
    }
  }
  return g;
}

namespace {
int binOf(int k, int num_sc, int n_fft) { return ((k - num_sc / 2) % n_fft + n_fft) % n_fft; }
}  // namespace

std::vector<cd> ofdmModulate(const PrsConfig& cfg, const std::vector<cd>& x) {
  const int n = cfg.fft_size, ncp = cfg.cpSamples();
  const int num_sc = cfg.numSubcarriers();
  if (static_cast<int>(x.size()) != num_sc) throw std::invalid_argument("ofdmModulate: need one value per subcarrier");
  std::vector<cd> freq(n, cd(0, 0)), time(n);
  for (int k = 0; k < num_sc; ++k) freq[binOf(k, num_sc, n)] = x[k];
  fftw_plan p = fftw_plan_dft_1d(n, reinterpret_cast<fftw_complex*>(freq.data()),
                                 reinterpret_cast<fftw_complex*>(time.data()), FFTW_BACKWARD, FFTW_ESTIMATE);
  fftw_execute(p);
  fftw_destroy_plan(p);
  std::vector<cd> out(n + ncp);
  const double s = 1.0 / std::sqrt(static_cast<double>(n));  // unitary: per-RE energy equals per-sample energy * N
  for (int i = 0; i < ncp; ++i) out[i] = time[n - ncp + i] * s;
  for (int i = 0; i < n; ++i) out[ncp + i] = time[i] * s;
  return out;
}

std::vector<cd> ofdmDemodulate(const PrsConfig& cfg, const std::vector<cd>& y) {
  const int n = cfg.fft_size, ncp = cfg.cpSamples();
  if (static_cast<int>(y.size()) != n + ncp) throw std::invalid_argument("ofdmDemodulate: wrong symbol length");
  std::vector<cd> time(y.begin() + ncp, y.end()), freq(n);
  fftw_plan p = fftw_plan_dft_1d(n, reinterpret_cast<fftw_complex*>(time.data()),
                                 reinterpret_cast<fftw_complex*>(freq.data()), FFTW_FORWARD, FFTW_ESTIMATE);
  fftw_execute(p);
  fftw_destroy_plan(p);
  const int num_sc = cfg.numSubcarriers();
  std::vector<cd> out(num_sc);
  const double s = 1.0 / std::sqrt(static_cast<double>(n));
  for (int k = 0; k < num_sc; ++k) out[k] = freq[binOf(k, num_sc, n)] * s;
  return out;
}

}  // namespace til::radio
