// Large-scale propagation of TR 38.901 V16.1.0 (path loss Table 7.4.1-1, LOS probability Table 7.4.2-1); see
// propagation.h for the formulas.
#include "toa_imu_localization/radio/propagation.h"

#include <algorithm>
#include <cmath>

#include "toa_imu_localization/radio/rng.h"

namespace til::radio {

const char* toString(PropagationModel m) {
  switch (m) {
    case PropagationModel::kInhOffice: return "inh_office";
    case PropagationModel::kInfSl: return "inf_sl";
    case PropagationModel::kInfDl: return "inf_dl";
    case PropagationModel::kInfSh: return "inf_sh";
    case PropagationModel::kInfDh: return "inf_dh";
    default: return "none";
  }
}

bool parsePropagationModel(const std::string& s, PropagationModel* out) {
  for (PropagationModel m : {PropagationModel::kNone, PropagationModel::kInhOffice, PropagationModel::kInfSl,
                             PropagationModel::kInfDl, PropagationModel::kInfSh, PropagationModel::kInfDh})
    if (s == toString(m)) {
      *out = m;
      return true;
    }
  return false;
}

double pathLossLosDb(PropagationModel m, double d, double f) {
  if (m == PropagationModel::kNone) return 0.0;
  if (m == PropagationModel::kInhOffice) return 32.4 + 17.3 * std::log10(d) + 20.0 * std::log10(f);
  return 31.84 + 21.50 * std::log10(d) + 19.00 * std::log10(f);
}

double pathLossNlosDb(PropagationModel m, double d, double f) {
  const double los = pathLossLosDb(m, d, f), ld = std::log10(d), lf = std::log10(f);
  switch (m) {
    case PropagationModel::kInhOffice: return std::max(los, 17.30 + 38.3 * ld + 24.9 * lf);
    case PropagationModel::kInfSl: return std::max(los, 33.0 + 25.5 * ld + 20.0 * lf);
    case PropagationModel::kInfDl:
      return std::max({los, 33.0 + 25.5 * ld + 20.0 * lf, 18.6 + 35.7 * ld + 20.0 * lf});
    case PropagationModel::kInfSh: return std::max(los, 32.4 + 23.0 * ld + 20.0 * lf);
    case PropagationModel::kInfDh: return std::max(los, 33.63 + 21.9 * ld + 20.0 * lf);
    default: return 0.0;
  }
}

double shadowFadingStdDb(PropagationModel m, bool los) {
  switch (m) {
    case PropagationModel::kInhOffice: return los ? 3.0 : 8.03;
    case PropagationModel::kInfSl: return los ? 4.3 : 5.7;
    case PropagationModel::kInfDl: return los ? 4.3 : 7.2;
    case PropagationModel::kInfSh: return los ? 4.3 : 5.9;
    case PropagationModel::kInfDh: return los ? 4.3 : 4.0;
    default: return 0.0;
  }
}

double losProbability(PropagationModel m, double d, double h_bs, double h_ut, const InfClutter& c) {
  if (m == PropagationModel::kNone) return 1.0;
  if (m == PropagationModel::kInhOffice) {
    if (d <= 1.2) return 1.0;
    if (d < 6.5) return std::exp(-(d - 1.2) / 4.7);
    return 0.32 * std::exp(-(d - 6.5) / 32.6);
  }
  double k = -c.size_m / std::log(1.0 - c.density);
  const bool high = m == PropagationModel::kInfSh || m == PropagationModel::kInfDh;
  if (high && h_bs > h_ut && c.height_m > h_ut) k *= (h_bs - h_ut) / (c.height_m - h_ut);
  return std::exp(-d / k);
}

double noisePerReDbm(double scs_hz, double nf_db) { return -174.0 + 10.0 * std::log10(scs_hz) + nf_db; }

double gaussianField(std::uint64_t s, const Vec3& p, double spacing_m, std::uint64_t which) {
  // Trilinear blend of i.i.d. N(0,1) node values, renormalised so that the field has unit variance everywhere.
  const Vec3 q = p / spacing_m;
  const double fx = std::floor(q.x()), fy = std::floor(q.y()), fz = std::floor(q.z());
  const double wx = q.x() - fx, wy = q.y() - fy, wz = q.z() - fz;
  double sum = 0.0, w2 = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    const double w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy) * (dz ? wz : 1 - wz);
    const auto ix = static_cast<std::int64_t>(fx) + dx, iy = static_cast<std::int64_t>(fy) + dy,
               iz = static_cast<std::int64_t>(fz) + dz;
    const std::uint64_t key = (static_cast<std::uint64_t>(ix & 0x1FFFFF)) |
                              (static_cast<std::uint64_t>(iy & 0x1FFFFF) << 21) |
                              (static_cast<std::uint64_t>(iz & 0x1FFFFF) << 42) | (which << 63);
    sum += w * hashedNormal(s, key);
    w2 += w * w;
  }
  return sum / std::sqrt(w2);
}

double normalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

}  // namespace til::radio
