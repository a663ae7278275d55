#include "toa_imu_localization/backend/imu_factor.h"

#include "toa_imu_localization/common/so3.h"

namespace til {
namespace backend {

ImuFactor::ImuFactor(Key pose_i, Key vel_i, Key bias_i, Key pose_j, Key vel_j, const Preintegration& pim)
    : Factor({pose_i, vel_i, bias_i, pose_j, vel_j}, MatX()), pim_(pim) {
  sqrt_info_ = sqrtInformationFromCovariance(repairedCovariance(pim.covariance(), kMinImuVariance, 1e-15, &repaired_));
}

VecX ImuFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  const Variable& Xi = x.at(keys_[0]);
  const Vec3 vi = x.vec3(keys_[1]);
  const Vec6 b = x.bias(keys_[2]);
  const Variable& Xj = x.at(keys_[3]);
  const Vec3 vj = x.vec3(keys_[4]);
  const Mat3& Ri = Xi.R;
  const Mat3& Rj = Xj.R;
  const Vec3 pi = Xi.x.head<3>(), pj = Xj.x.head<3>();
  const double T = pim_.deltaT();
  const Vec3& g = pim_.noise().gravity_world;
  const Vec3 dbg = b.head<3>() - pim_.biasLin().head<3>();

  const Vec3 phi_b = pim_.dR_dbg() * dbg;
  const Mat3 dR_corr = pim_.deltaR() * so3::Exp(phi_b);
  const Mat3 E = dR_corr.transpose() * Ri.transpose() * Rj;
  const Vec3 rR = so3::Log(E);
  const Vec3 v_term = Ri.transpose() * (vj - vi - g * T);
  const Vec3 p_term = Ri.transpose() * (pj - pi - vi * T - 0.5 * g * T * T);
  VecX r(9);
  r << rR, v_term - pim_.correctedDeltaV(b), p_term - pim_.correctedDeltaP(b);

  if (J) {
    J->resize(5);
    const Mat3 JrInv = so3::rightJacobianInverse(rR);
    const Mat3 RiT = Ri.transpose();
    MatX& JXi = (*J)[0];
    MatX& JVi = (*J)[1];
    MatX& JBi = (*J)[2];
    MatX& JXj = (*J)[3];
    MatX& JVj = (*J)[4];
    JXi.setZero(9, 6);
    JVi.setZero(9, 3);
    JBi.setZero(9, 6);
    JXj.setZero(9, 6);
    JVj.setZero(9, 3);
    // Rotation residual.
    JXi.block<3, 3>(0, 0) = -JrInv * Rj.transpose() * Ri;
    JXj.block<3, 3>(0, 0) = JrInv;
    JBi.block<3, 3>(0, 0) = -JrInv * E.transpose() * so3::rightJacobian(phi_b) * pim_.dR_dbg();
    // Velocity residual: d/dtheta_i of R_i^T u = [R_i^T u]x.
    JXi.block<3, 3>(3, 0) = so3::hat(v_term);
    JVi.block<3, 3>(3, 0) = -RiT;
    JVj.block<3, 3>(3, 0) = RiT;
    JBi.block<3, 3>(3, 0) = -pim_.dV_dbg();
    JBi.block<3, 3>(3, 3) = -pim_.dV_dba();
    // Position residual.
    JXi.block<3, 3>(6, 0) = so3::hat(p_term);
    JXi.block<3, 3>(6, 3) = -RiT;
    JXj.block<3, 3>(6, 3) = RiT;
    JVi.block<3, 3>(6, 0) = -RiT * T;
    JBi.block<3, 3>(6, 0) = -pim_.dP_dbg();
    JBi.block<3, 3>(6, 3) = -pim_.dP_dba();
  }
  return r;
}

namespace {
VecX biasSigmas(double gw, double aw, double dt) {
  VecX s(6);
  const double sq = std::sqrt(std::max(dt, kMinBiasWalkDt));
  s << Vec3::Constant(gw * sq), Vec3::Constant(aw * sq);
  return s;
}
}  // namespace

BiasRandomWalkFactor::BiasRandomWalkFactor(Key bi, Key bj, double gw, double aw, double dt)
    : Factor({bi, bj}, sqrtInformationFromSigmas(biasSigmas(gw, aw, dt))) {}

VecX BiasRandomWalkFactor::evaluate(const Values& x, std::vector<MatX>* J) const {
  if (J) {
    J->resize(2);
    (*J)[0] = -MatX::Identity(6, 6);
    (*J)[1] = MatX::Identity(6, 6);
  }
  return x.bias(keys_[1]) - x.bias(keys_[0]);
}

}  // namespace backend
}  // namespace til
