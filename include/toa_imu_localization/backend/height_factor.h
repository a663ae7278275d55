/// @file height_factor.h
/// @brief A downward range sensor (a laser time-of-flight ranger looking along the body's -z axis) over a flat
///        floor: the measured range d to the floor plane z = f satisfies p_z - d (R e_z)_z = f, so
///            r = d - (p_z - f) / (R e_z)_z,
///        with the pose (R, p) and the floor height f a Scalar variable (one per flight: the floor is not known in
///        the anchors' frame, and the sensor's offset from the body origin goes into it too). The tilt enters
///        through (R e_z)_z = cos(tilt); the factor refuses tilts over 60 deg (the ray then leaves any room).
///        Sigma = sigma_m^2. (The laser-altimeter model of e.g. Forster et al. / the Crazyflie's own EKF,
///        Mueller, Hamer, D'Andrea, "Fusing ultra-wideband range measurements with accelerometers and rate gyroscopes
///        for quadrocopter state estimation", ICRA 2015, which also uses the range / cos(tilt) relation.)
#pragma once

#include "toa_imu_localization/backend/factor.h"

namespace til {
namespace backend {

class HeightFactor : public Factor {
 public:
  HeightFactor(Key pose, Key floor, double range_m, double sigma_m);
  VecX evaluate(const Values& x, std::vector<MatX>* J) const override;
  /// r = measured - predicted: an obstacle under the vehicle shortens the range (r negative).
  double lateMeasurementSign() const override { return 1.0; }
  double range() const { return range_m_; }

 private:
  double range_m_;
};

}  // namespace backend
}  // namespace til
