/// @file propagation.h
/// @brief Large-scale propagation of 3GPP TR 38.901 V16.1.0: path loss and shadow-fading std of Table 7.4.1-1 for
/// InH-Office and the InF subscenarios (LOS / NLOS), the LOS probability of Table 7.4.2-1 (InH-Mixed office, InF),
/// thermal noise per resource element, and a spatially consistent LOS state (§7.6.3.1: a uniform random variable
/// that varies smoothly with the receiver position, compared with the LOS probability).
///
/// Distances in metres, carrier f in GHz, heights in metres, losses in dB.
#pragma once

#include <cstdint>
#include <string>

#include "toa_imu_localization/common/types.h"

namespace til::radio {

/// The TR 38.901 scenario whose path loss and LOS probability a link budget uses.
enum class PropagationModel { kNone, kInhOffice, kInfSl, kInfDl, kInfSh, kInfDh };
/// "none", "inh_office", "inf_sl", "inf_dl", "inf_sh", "inf_dh".
const char* toString(PropagationModel m);
/// The inverse of toString; false for an unknown name.
bool parsePropagationModel(const std::string& s, PropagationModel* out);

/// InF clutter parameters (TR 38.901 Table 7.2-4): density r in [0, 1), typical clutter size d_clutter [m],
/// clutter height h_c [m].
struct InfClutter {
  double density = 0.4;
  double size_m = 2.0;
  double height_m = 6.0;
};

/// LOS path loss [dB] of Table 7.4.1-1 at 3D distance d3d_m and carrier fc_ghz (the formula, no clamping to the
/// validity range: the caller's min_range_m keeps d3d >= 0.5 m). kNone: 0.
///  InH-Office LOS: 32.4 + 17.3 log10 d + 20 log10 f
///  InF-LOS:        31.84 + 21.50 log10 d + 19.00 log10 f
double pathLossLosDb(PropagationModel m, double d3d_m, double fc_ghz);
/// NLOS path loss [dB] of Table 7.4.1-1 (each the max with the LOS path loss, as the table prescribes):
///  InH-Office NLOS: max(PL_LOS, 17.30 + 38.3 log10 d + 24.9 log10 f)
///  InF-SL: max(PL_LOS, 33 + 25.5 log10 d + 20 log10 f)
///  InF-DL: max(PL_LOS, PL_SL, 18.6 + 35.7 log10 d + 20 log10 f)
///  InF-SH: max(PL_LOS, 32.4 + 23.0 log10 d + 20 log10 f)
///  InF-DH: max(PL_LOS, 33.63 + 21.9 log10 d + 20 log10 f)
double pathLossNlosDb(PropagationModel m, double d3d_m, double fc_ghz);
/// Shadow-fading std [dB] of Table 7.4.1-1: InH LOS 3, NLOS 8.03; InF LOS 4.3, SL 5.7, DL 7.2, SH 5.9, DH 4.0.
double shadowFadingStdDb(PropagationModel m, bool los);
/// LOS probability of Table 7.4.2-1 at 2D distance d2d_m:
///  InH-Mixed office: 1 (d <= 1.2), exp(-(d - 1.2) / 4.7) (1.2 < d < 6.5), 0.32 exp(-(d - 6.5) / 32.6) (d >= 6.5)
///  InF-SL, InF-DL: exp(-d / k), k = -d_clutter / ln(1 - r)
///  InF-SH, InF-DH: exp(-d / k), k = -d_clutter / ln(1 - r) * (h_BS - h_UT) / (h_c - h_UT)
/// (for SH/DH with h_BS <= h_UT or h_c <= h_UT the low-antenna formula is used). kNone: 1.
double losProbability(PropagationModel m, double d2d_m, double h_bs_m, double h_ut_m, const InfClutter& clutter);
/// Thermal noise power of one resource element [dBm]: -174 dBm/Hz + 10 log10(scs_hz) + noise figure.
double noisePerReDbm(double scs_hz, double noise_figure_db);

/// A Gaussian random field of unit variance over positions: i.i.d. N(0,1) node values on a cubic grid of spacing
/// spacing_m (hashed from the stream seed s and the node), trilinearly blended and renormalised (the spatial
/// consistency of the channel's large-scale parameters; `which` in {0, 1} selects one of two independent fields).
double gaussianField(std::uint64_t s, const Vec3& p, double spacing_m, std::uint64_t which = 0);
/// Standard normal CDF.
double normalCdf(double x);

}  // namespace til::radio
