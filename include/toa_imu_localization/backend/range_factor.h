/// @file range_factor.h
/// @brief TOA range factor between a pose and a base station position.
///
/// r = d_measured - || p + R l_body - L ||, with l_body the body-to-antenna lever arm (body frame) and L the
/// base station position (world). The paper's TOA factor (Kabiri et al. 2023, eq. (10)) with l_body = 0;
/// compare GTSAM's RangeFactor (gtsam/sam/RangeFactor.h). Sigma = sigma_range^2.
#pragma once

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

class RangeFactor : public Factor {
 public:
  RangeFactor(Key pose, Key base_station, double range_m, double sigma_m, const Vec3& lever_arm_body = Vec3::Zero());
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  double range() const { return range_m_; }

 private:
  double range_m_;
  Vec3 lever_arm_body_;
};

}  // namespace backend
}  // namespace til
