// Mirrors flypar/robot/dynamics.py (passive_chain_model, full_dynamics) as one pass per
// tick: the Python reference evaluates the same terms function by function.
#include "robot/dynamics.hpp"

#include <stdexcept>

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/math/rpy.hpp>

namespace flypar {

namespace {
constexpr auto LOCAL = pinocchio::LOCAL;
constexpr auto WORLD_ALIGNED = pinocchio::LOCAL_WORLD_ALIGNED;
}  // namespace

TermsEvaluator::TermsEvaluator(RobotPtr robot)
    : robot_(std::move(robot)),
      data_(robot_->model),
      chain_data_(robot_->chain_model),
      drone_mass_(robot_->drone_mass) {
  const Robot& r = *robot_;
  const Indices& i = r.idx;
  const int nv = r.nv();
  if (nv != NV)
    throw std::invalid_argument("the compiled engine expects the robot's 15 velocities");
  q_ = pinocchio::neutral(r.model);
  v_.setZero(nv);
  a_.setZero(nv);
  S_.setZero();
  S_.row(i.joint1_v) = r.joint_angle_map.row(0);
  S_.row(i.joint3_v) = r.joint_angle_map.row(1);
  S_.row(i.joint2_v) = r.joint_angle_map.row(2);
  M15_.setZero();
  J6_.setZero();
  // joint ②'s motion in the tip frame (its own frame): a constant column of J_tip
  Vec q0, v0;
  Vec9 q9 = Vec9::Zero();
  q9[Z] = 1.0;
  q9[PHI] = 1.0;
  q9[Q21] = 1.0;
  to_pinocchio(r, data_, q9, Vec9::Zero(), q0, v0);
  pinocchio::computeJointJacobians(r.model, data_, q0);
  pinocchio::getFrameJacobian(r.model, data_, r.tip, LOCAL, J6_);
  joint2_axis_ = J6_.col(i.joint2_v);
}

void TermsEvaluator::load(const Vec9& q9, const Vec9& v9) {
  const Robot& r = *robot_;
  const auto& model = r.model;
  const Indices& i = r.idx;
  const Vec3 rpy(q9[PHI], q9[THETA], q9[PSI]);
  const Vec3 rpy_dot(v9[PHI], v9[THETA], v9[PSI]);
  const Eigen::Matrix3d R = pinocchio::rpy::rpyToMatrix(rpy);
  q_.segment<3>(i.root_q) = q9.head<3>();
  q_.segment<4>(i.root_q + 3) = Eigen::Quaterniond(R).coeffs();
  q_[i.joint1_q] = q9[PHI1] - q9[PHI];
  q_[i.joint3_q] = q9[Q21];
  q_[i.joint2_q] = q9[PHI2] - q9[PHI] - q9[Q21];
  q_.segment<7>(i.drone2_q) << 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  const Eigen::Matrix3d J_rpy = pinocchio::rpy::computeRpyJacobian(rpy);
  const Vec3 v_lin = R.transpose() * v9.head<3>();
  const Vec3 omega = J_rpy * rpy_dot;
  v_.segment<3>(i.root_v) = v_lin;
  v_.segment<3>(i.root_v + 3) = omega;
  v_[i.joint1_v] = v9[PHI1] - v9[PHI];
  v_[i.joint3_v] = v9[Q21];
  v_[i.joint2_v] = v9[PHI2] - v9[PHI] - v9[Q21];
  v_.segment<6>(i.drone2_v).setZero();
  // close the loop: drone 2 from tree A (Robot.close_loop)
  pinocchio::forwardKinematics(model, data_, q_, v_);
  const pinocchio::SE3 cut = pinocchio::updateFramePlacement(model, data_, r.cut);
  tip_in_drone2_ = pinocchio::updateFramePlacement(model, data_, r.tip);
  const pinocchio::Motion v_cut = pinocchio::getFrameVelocity(model, data_, r.cut, LOCAL);
  const pinocchio::Motion v_joint2 = pinocchio::getFrameVelocity(model, data_, r.tip, LOCAL);
  const pinocchio::SE3 drone2 = cut * tip_in_drone2_.inverse();
  q_.segment<3>(i.drone2_q) = drone2.translation();
  q_.segment<4>(i.drone2_q + 3) = Eigen::Quaterniond(drone2.rotation()).coeffs();
  v_.segment<6>(i.drone2_v) = tip_in_drone2_.act(v_cut - v_joint2).toVector();
  // the velocity map S; J_tip's drone-2 block is the adjoint of tip_in_drone2⁻¹.
  // J_cut has zero columns on tree B, so the stale drone-2 rows of S do not matter.
  S_.block<3, 3>(i.root_v, 0) = R.transpose();
  S_.block<3, 1>(i.root_v + 3, PSI) = J_rpy.col(2);
  S_.block<3, 1>(i.root_v + 3, THETA) = J_rpy.col(1);
  S_.block<3, 1>(i.root_v + 3, PHI) = J_rpy.col(0);
  pinocchio::computeJointJacobians(model, data_, q_);
  J6_.setZero();
  pinocchio::getFrameJacobian(model, data_, r.cut, LOCAL, J6_);
  relative_.noalias() = J6_ * S_;
  relative_.noalias() -= joint2_axis_ * S_.row(i.joint2_v);
  const pinocchio::SE3::ActionMatrixType Ad = tip_in_drone2_.toActionMatrix();
  S_.block<6, 9>(i.drone2_v, 0).noalias() = Ad * relative_;
  // the drift acceleration Ṡ v9 (zero on the joints, and on drone 2 until solved)
  a_.segment<6>(i.drone2_v).setZero();
  a_.segment<3>(i.root_v) = v_lin.cross(omega);  // = −ω × v
  a_.segment<3>(i.root_v + 3) =
      pinocchio::rpy::computeRpyJacobianTimeDerivative(rpy, rpy_dot) * rpy_dot;
  pinocchio::forwardKinematics(model, data_, q_, v_, a_);
  const pinocchio::Motion a_cut = pinocchio::getFrameAcceleration(model, data_, r.cut, LOCAL);
  const pinocchio::Motion a_tip = pinocchio::getFrameAcceleration(model, data_, r.tip, LOCAL);
  a_.segment<6>(i.drone2_v).noalias() = Ad * (a_cut - a_tip).toVector();
}

void TermsEvaluator::mass_matrix(const pinocchio::Model& model, pinocchio::Data& data) {
  pinocchio::crba(model, data, q_);
  M15_ = data.M.selfadjointView<Eigen::Upper>();  // only the upper triangle is filled
}

void TermsEvaluator::chain_terms(const Vec9& q9, const Vec9& v9, TickTerms& out) {
  Vec9 planar_q9 = q9, planar_v9 = v9;
  for (int k : {X, PSI, THETA}) planar_q9[k] = planar_v9[k] = 0.0;
  load(planar_q9, planar_v9);
  const Robot& r = *robot_;
  const auto& model = r.model;
  Eigen::Matrix<double, NV, 4> S_p;
  for (int k = 0; k < 4; ++k) S_p.col(k) = S_.col(Q_P[k]);
  // J_p and J̇_p q̇_p from tree A's frames at joints ① and ② (eq. 2)
  Mat4 J_p;
  Vec4 drift;
  J6_.setZero();
  pinocchio::getJointJacobian(model, data_, r.joint1, WORLD_ALIGNED, J6_);
  J_p.topRows<2>().noalias() = J6_.middleRows<2>(1) * S_p;
  J6_.setZero();
  pinocchio::getFrameJacobian(model, data_, r.cut, WORLD_ALIGNED, J6_);
  J_p.bottomRows<2>().noalias() = J6_.middleRows<2>(1) * S_p;
  drift.head<2>() =
      pinocchio::getClassicalAcceleration(model, data_, r.joint1, WORLD_ALIGNED).linear().tail<2>();
  drift.tail<2>() = pinocchio::getFrameClassicalAcceleration(model, data_, r.cut, WORLD_ALIGNED)
                        .linear()
                        .tail<2>();
  mass_matrix(r.chain_model, chain_data_);
  const Mat4 M_p = S_p.transpose() * M15_ * S_p;
  const Vec4 c_p =
      S_p.transpose() * pinocchio::rnea(r.chain_model, chain_data_, q_, v_, a_);
  out.J_pT_lu.compute(J_p.transpose());
  const Vec4 gravity4(0.0, -r.gravity, 0.0, -r.gravity);
  out.J_p = J_p;
  out.M_p = M_p;
  out.c_p = c_p;
  out.drift = drift - gravity4;
  out.M_t = out.J_pT_lu.solve(M_p) + drone_mass_ * J_p;  // eq. (11)
  out.c_t = out.J_pT_lu.solve(c_p) + drone_mass_ * out.drift;
}

void TermsEvaluator::tick_terms(const Vec9& q9, const Vec9& v9, TickTerms& out) {
  chain_terms(q9, v9, out);
  load(q9, v9);
  const Robot& r = *robot_;
  const auto& model = r.model;
  Eigen::Matrix<double, 6, 9> J_1, J_2;
  J6_.setZero();
  pinocchio::getFrameJacobian(model, data_, r.drone1_com, LOCAL, J6_);
  J_1.noalias() = J6_ * S_;
  J6_.setZero();
  pinocchio::getFrameJacobian(model, data_, r.drone2_com, LOCAL, J6_);
  J_2.noalias() = J6_ * S_;
  out.J_f.row(0) = J_1.row(2);
  out.J_f.row(1) = J_2.row(2);
  out.J_tau.topRows<3>() = J_1.bottomRows<3>();
  out.J_tau.bottomRows<3>() = J_2.bottomRows<3>();
  mass_matrix(model, data_);
  M9_.noalias() = S_.transpose() * M15_ * S_;
  out.c.noalias() = S_.transpose() * pinocchio::rnea(model, data_, q_, v_, a_);
  out.M_llt.compute(M9_);
  Eigen::Matrix<double, 9, 4> E_a = Eigen::Matrix<double, 9, 4>::Zero();
  for (int k = 0; k < 4; ++k) E_a(Q_A[k], k) = 1.0;
  out.M_inv_a = out.M_llt.solve(E_a).transpose();  // rows of M⁻¹ (M symmetric)
  out.A_tau.noalias() = out.M_inv_a * out.J_tau.transpose();
  llt4_.compute(out.A_tau * out.A_tau.transpose());
  out.A_tau_pinv.noalias() = out.A_tau.transpose() * llt4_.solve(Mat4::Identity());
  pinocchio::centerOfMass(model, data_, q_, v_, false);
  out.x_G = data_.com[0][0];
  out.vx_G = data_.vcom[0][0];
  out.h_G = data_.com[0][2] - q9[2];
  out.M_x = M9_.row(0).transpose();
}

}  // namespace flypar
