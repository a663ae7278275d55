/// @file prs.h
/// @brief 5G NR numerology and the downlink positioning reference signal (DL-PRS) of 3GPP TS 38.211 V16:
/// Gold sequence (§5.2.1), PRS sequence and c_init (§7.4.1.7.2), resource-element mapping (§7.4.1.7.3).
///
/// References: 3GPP TS 38.211 "NR; Physical channels and modulation", §4.2-4.3 (numerology, frame structure),
/// §5.2.1 (pseudo-random sequence), §5.3.1 (OFDM baseband signal, cyclic prefix), §7.4.1.7 (DL-PRS).
#pragma once

#include <complex>
#include <cstdint>
#include <string>
#include <vector>

namespace til::radio {

using cd = std::complex<double>;

/// Numerology and PRS resource of one scenario (Table I of the paper). Defaults: the 400 MHz mmMAGIC case.
struct PrsConfig {
  double scs_khz = 120.0;   ///< subcarrier spacing 15 * 2^mu [kHz]; mu in 0..4 (TS 38.211 §4.2)
  int num_rb = 275;         ///< PRS bandwidth in resource blocks (12 subcarriers each); 1..275, <= fft_size / 12
  int fft_size = 4096;      ///< OFDM FFT size; sample rate = fft_size * scs
  int comb_size = 6;        ///< K_comb in {2, 4, 6, 12} (TS 38.211 §7.4.1.7.3)
  int num_symbols = 6;      ///< L_PRS in {2, 4, 6, 12}, L_PRS >= K_comb and L_PRS mod K_comb == 0
  int start_symbol = 0;     ///< l_start: first PRS symbol in the slot, l_start + L_PRS <= 14
  int slot = 0;             ///< n_{s,f}: slot number in the frame used in c_init, 0..10*2^mu-1
  /// All problems with this configuration (empty if valid); each message names the offending key.
  std::vector<std::string> validate() const;

  int mu() const;                                          ///< numerology index from scs_khz (-1 if invalid)
  int numSubcarriers() const { return 12 * num_rb; }       ///< occupied subcarriers
  double sampleRateHz() const { return fft_size * scs_khz * 1e3; }
  double sampleSpacingM() const;                           ///< c / sample rate [m]
  /// Normal-CP length in samples (TS 38.211 §5.3.1: 144 * kappa * 2^-mu Tc = 144 / 2048 * N_fft samples).
  int cpSamples() const { return 144 * fft_size / 2048; }
  double cpDurationS() const { return cpSamples() / sampleRateHz(); }
  double symbolDurationS() const { return (fft_size + cpSamples()) / sampleRateHz(); }
};

/// The k' table of TS 38.211 Table 7.4.1.7.3-1: frequency offset of PRS symbol `l_rel` = l - l_start.
/// Returns -1 for an unsupported comb size or l_rel outside 0..num_symbols-1 (the table repeats for L > K).
int prsKPrime(int comb_size, int l_rel);

/// Length-31 Gold sequence c(0..n-1) of TS 38.211 §5.2.1 with x2 initialised LSB-first from c_init.
std::vector<std::uint8_t> goldSequence(std::uint32_t c_init, int n);

/// c_init of the DL-PRS sequence (TS 38.211 §7.4.1.7.2):
/// (2^22 floor(n_ID/1024) + 2^10 (N_symb_slot n_slot + l + 1)(2 (n_ID mod 1024) + 1) + (n_ID mod 1024)) mod 2^31.
std::uint32_t prsCinit(int n_id, int n_slot, int l, int n_symb_slot = 14);

/// QPSK PRS sequence r(m), m = 0..n-1: r(m) = ((1 - 2c(2m)) + j(1 - 2c(2m+1))) / sqrt(2) (TS 38.211 §7.4.1.7.2).
std::vector<cd> prsSequence(std::uint32_t c_init, int n);

/// The PRS of one BS on the carrier: for each occupied subcarrier (0..12*num_rb-1, lowest frequency first) the
/// OFDM symbol (relative to l_start) carrying it and the transmitted QPSK value. With L_PRS = K_comb every
/// subcarrier is carried exactly once; with L_PRS = 2 K_comb etc. the first K_comb symbols are used (the
/// correlator combines one full comb cycle; documented in docs/radio.md).
struct PrsGrid {
  int num_subcarriers = 0;
  std::vector<int> symbol_of_subcarrier;  ///< l - l_start, -1 if not carried
  std::vector<cd> value;                  ///< a_{k,l} (beta_PRS = 1), 0 if not carried
  /// Per symbol (l - l_start), the subcarriers carried, ascending.
  std::vector<std::vector<int>> subcarriers_of_symbol;
};

/// Map the PRS of (n_id, comb offset) onto the grid: k = K_comb m + ((k_offset + k') mod K_comb),
/// a_{k,l} = r_l(m) with r_l generated from c_init(n_id, slot, l) (TS 38.211 §7.4.1.7.3). Throws std::invalid_argument
/// if the configuration is invalid.
PrsGrid buildPrsGrid(const PrsConfig& cfg, int n_id, int comb_offset);

/// A time-domain OFDM modulator / demodulator at FFT size N with normal CP (TS 38.211 §5.3.1), used by tests to
/// check that the frequency-domain signal model of the generator equals the sampled OFDM signal. Subcarrier k
/// (0..num_sc-1) sits at baseband frequency (k - num_sc/2) * scs, i.e. FFT bin (k - num_sc/2) mod N.
std::vector<cd> ofdmModulate(const PrsConfig& cfg, const std::vector<cd>& subcarrier_values);
std::vector<cd> ofdmDemodulate(const PrsConfig& cfg, const std::vector<cd>& samples_with_cp);

}  // namespace til::radio
