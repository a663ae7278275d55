// DL-PRS of TS 38.211 §5.2.1 / §7.4.1.7: c_init, Gold sequence (against py3gpp vectors), QPSK, comb mapping,
// configuration errors, OFDM modulation.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "toa_imu_localization/radio/prs.h"
#include "toa_imu_localization/radio/toa_config.h"

using namespace til::radio;

TEST(RadioPrs, CinitMatchesSpecTestVector) {
  // RADIO_FACTS.md: n_ID = 123, n_slot = 3, l = 5 -> 2^10 * 48 * 247 + 123 = 12140667 (exact integer arithmetic).
  EXPECT_EQ(prsCinit(123, 3, 5), 12140667u);
  // n_ID >= 1024 exercises the 2^22 term: 2^22 * 3 + 2^10 * (14*79 + 14) * (2*1023 + 1) + 1023, mod 2^31.
  const std::uint64_t expect = (3ULL * (1ULL << 22) + 1024ULL * (14 * 79 + 14) * 2047ULL + 1023ULL) % (1ULL << 31);
  EXPECT_EQ(prsCinit(4095, 79, 13), static_cast<std::uint32_t>(expect));
}

TEST(RadioPrs, GoldSequenceMatchesPy3gppVectors) {
  std::ifstream in(std::string(TIL_SOURCE_DIR) + "/test/data/gold_py3gpp.txt");
  ASSERT_TRUE(in.good()) << "test/data/gold_py3gpp.txt missing";
  std::string line;
  int rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    int n_id, n_slot, l, n;
    std::uint32_t c_init;
    std::string bits;
    ASSERT_TRUE(ss >> n_id >> n_slot >> l >> c_init >> n >> bits);
    EXPECT_EQ(prsCinit(n_id, n_slot, l), c_init) << "c_init of n_id " << n_id;
    const auto c = goldSequence(c_init, n);
    std::string mine;
    for (auto b : c) mine += static_cast<char>('0' + b);
    EXPECT_EQ(mine, bits) << "Gold sequence for c_init " << c_init;  // bit-exact: any error is a real mismatch
    ++rows;
  }
  EXPECT_GE(rows, 5);
}

TEST(RadioPrs, MsbFirstLoadingWouldFail) {
  // The published pitfall: loading x2 MSB-first. c_init = 1 LSB-first differs from the bit-reversed load, so the
  // test above can detect it: compare with c_init = 2^30 (what MSB-first loading of 1 amounts to).
  EXPECT_NE(goldSequence(1, 64), goldSequence(1u << 30, 64));
}

TEST(RadioPrs, QpskSymbolsHaveUnitPowerAndFollowTheBits) {
  const auto c = goldSequence(12140667, 40);
  const auto r = prsSequence(12140667, 20);
  for (int m = 0; m < 20; ++m) {
    EXPECT_NEAR(std::norm(r[m]), 1.0, 1e-15);  // exact up to rounding of 1/sqrt(2)
    EXPECT_EQ(r[m].real() > 0, c[2 * m] == 0);
    EXPECT_EQ(r[m].imag() > 0, c[2 * m + 1] == 0);
  }
}

TEST(RadioPrs, KPrimeTableOfTs38211) {
  const int k6[] = {0, 3, 1, 4, 2, 5};
  for (int l = 0; l < 6; ++l) EXPECT_EQ(prsKPrime(6, l), k6[l]);
  const int k12[] = {0, 6, 3, 9, 1, 7, 4, 10, 2, 8, 5, 11};
  for (int l = 0; l < 12; ++l) EXPECT_EQ(prsKPrime(12, l), k12[l]);
  EXPECT_EQ(prsKPrime(4, 1), 2);
  EXPECT_EQ(prsKPrime(2, 1), 1);
  EXPECT_EQ(prsKPrime(5, 0), -1);
}

TEST(RadioPrs, Comb6SixSymbolsCoverEverySubcarrierOnce) {
  PrsConfig cfg;  // 275 RBs, comb 6, 6 symbols
  for (int offset = 0; offset < 6; ++offset) {
    const PrsGrid g = buildPrsGrid(cfg, 7, offset);
    std::vector<int> hits(cfg.numSubcarriers(), 0);
    int total = 0;
    for (const auto& ks : g.subcarriers_of_symbol) {
      EXPECT_EQ(static_cast<int>(ks.size()), cfg.numSubcarriers() / 6);
      for (int k : ks) ++hits[k], ++total;
    }
    EXPECT_EQ(total, 3300);
    for (int k = 0; k < cfg.numSubcarriers(); ++k) ASSERT_EQ(hits[k], 1) << "subcarrier " << k << " offset " << offset;
    // Symbol 0 carries k = 6m + offset (k' = 0); symbol 1 carries 6m + (offset + 3) mod 6.
    EXPECT_EQ(g.subcarriers_of_symbol[0].front(), offset);
    EXPECT_EQ(g.subcarriers_of_symbol[1].front(), (offset + 3) % 6);
  }
}

TEST(RadioPrs, OtherValidCombsCoverEverySubcarrier) {
  for (int comb : {2, 4, 12}) {
    PrsConfig cfg;
    cfg.comb_size = comb;
    cfg.num_symbols = 12;
    const PrsGrid g = buildPrsGrid(cfg, 3, 1);
    for (int k = 0; k < cfg.numSubcarriers(); ++k) ASSERT_GE(g.symbol_of_subcarrier[k], 0) << "comb " << comb;
  }
}

TEST(RadioPrs, DifferentBsGetDifferentSequences) {
  PrsConfig cfg;
  const PrsGrid a = buildPrsGrid(cfg, 1, 0), b = buildPrsGrid(cfg, 2, 0);
  int same = 0;
  for (int k = 0; k < cfg.numSubcarriers(); ++k) same += std::abs(a.value[k] - b.value[k]) < 1e-12;
  // Independent QPSK symbols agree with probability 1/4: 825 expected, 6 sigma is +-150.
  EXPECT_NEAR(same, 825, 150);
}

static bool mentions(const std::vector<std::string>& problems, const std::string& key) {
  for (const auto& p : problems)
    if (p.find(key) != std::string::npos) return true;
  return false;
}

TEST(RadioPrs, InvalidConfigurationsNameTheParameter) {
  PrsConfig c;
  c.num_symbols = 4;  // comb 6 with 4 symbols: disallowed
  EXPECT_TRUE(mentions(c.validate(), "num_symbols")) << "comb/symbol combination";
  c = PrsConfig();
  c.comb_size = 3;
  EXPECT_TRUE(mentions(c.validate(), "comb_size"));
  c = PrsConfig();
  c.fft_size = 2048;  // 3300 subcarriers do not fit
  EXPECT_TRUE(mentions(c.validate(), "num_rb"));
  c = PrsConfig();
  c.num_rb = 300;
  EXPECT_TRUE(mentions(c.validate(), "num_rb"));
  c = PrsConfig();
  c.scs_khz = 100;
  EXPECT_TRUE(mentions(c.validate(), "scs_khz"));
  c = PrsConfig();
  c.start_symbol = 10;
  EXPECT_TRUE(mentions(c.validate(), "start_symbol"));
  EXPECT_TRUE(PrsConfig().validate().empty());
  EXPECT_THROW(buildPrsGrid(PrsConfig(), 5000, 0), std::invalid_argument);
}

TEST(RadioPrs, NumerologyOfTableI) {
  PrsConfig c;
  c.scs_khz = 30;
  EXPECT_DOUBLE_EQ(c.sampleRateHz(), 122.88e6);
  EXPECT_NEAR(c.sampleSpacingM(), 2.4397, 1e-4);  // c / 122.88 MHz
  EXPECT_EQ(c.cpSamples(), 288);                  // TS 38.211 §5.3.1 at N = 4096
}

TEST(RadioPrs, OfdmRoundTripAndDelayInsideCpIsAPhaseRamp) {
  // The generator works per subcarrier: y_k = x_k exp(-j 2 pi f_k tau). Check against the sampled OFDM signal:
  // delay the time-domain symbol (with CP) by an integer number of samples < CP, demodulate, compare.
  PrsConfig cfg;
  const PrsGrid g = buildPrsGrid(cfg, 9, 2);
  const auto tx = ofdmModulate(cfg, g.value);
  const auto back = ofdmDemodulate(cfg, tx);
  for (int k = 0; k < cfg.numSubcarriers(); ++k) ASSERT_NEAR(std::abs(back[k] - g.value[k]), 0.0, 1e-12);
  const int delay = 100;  // samples, < 288 CP
  std::vector<cd> rx(tx.size(), cd(0, 0));
  // Previous symbol is the same PRS symbol (cyclic continuation), so the delayed window stays inside this symbol.
  for (size_t i = 0; i < tx.size(); ++i) rx[i] = tx[(i + tx.size() - delay) % tx.size()];
  // Rebuild the CP-consistent received symbol: samples before the delay come from the previous symbol's tail.
  const int n = cfg.fft_size, ncp = cfg.cpSamples();
  for (int i = 0; i < delay; ++i) rx[i] = tx[ncp + n - delay + i];
  const auto y = ofdmDemodulate(cfg, rx);
  for (int k = 0; k < cfg.numSubcarriers(); k += 97) {
    const double f_norm = static_cast<double>(k - cfg.numSubcarriers() / 2) / n;
    const cd expect = g.value[k] * std::polar(1.0, -2.0 * M_PI * f_norm * delay);
    EXPECT_NEAR(std::abs(y[k] - expect), 0.0, 1e-9) << "subcarrier " << k;
  }
}
