// The model terms of one control tick, from Pinocchio at a measured state.
// Mirrors flypar/robot/dynamics.py: passive_chain_model (eq. 11) and full_dynamics
// (eq. 14-17), evaluated in one pass over Pinocchio with preallocated buffers.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "robot/model.hpp"

namespace flypar {

// flypar.robot.dynamics.TickTerms: every model term one tick of the cascade needs.
struct TickTerms {
  Mat4 M_t;                                // (4, 4) eq. (11), at the plane's projection
  Vec4 c_t;                                // (4,) eq. (11)
  Vec9 c;                                  // (9,) eq. (14)
  Eigen::Matrix<double, 2, 9> J_f;         // eq. (17)
  Eigen::Matrix<double, 6, 9> J_tau;       // eq. (17)
  Eigen::Matrix<double, 4, 9> M_inv_a;     // eq. (16)
  Eigen::Matrix<double, 4, 6> A_tau;       // eq. (17)
  Eigen::Matrix<double, 6, 4> A_tau_pinv;  // A_τᵀ (A_τ A_τᵀ)⁻¹ (eq. 28)
  Eigen::LLT<Mat9> M_llt;                  // Cholesky of M (eq. 14)
  Eigen::PartialPivLU<Mat4> J_pT_lu;       // LU of J_pᵀ (eq. 2, 7)
  double x_G = 0.0, vx_G = 0.0;            // CoM along x (m) and its rate (m/s)
  double h_G = 0.0;                        // the CoM's height above the tool (m)
  Vec9 M_x = Vec9::Zero();                 // M's x row (eq. 14)
  // for the chain loop through a planned crossing (flypar/control/crossing.py)
  Mat4 J_p = Mat4::Zero(), M_p = Mat4::Zero();  // eq. (2), eq. (6)
  Vec4 c_p = Vec4::Zero();                      // eq. (6)
  Vec4 drift = Vec4::Zero();                    // J̇_p q̇_p − [g; g]
};

// Evaluates TickTerms (flypar.robot.dynamics.tick_terms); owns its Pinocchio Data.
class TermsEvaluator {
 public:
  explicit TermsEvaluator(RobotPtr robot);
  // M_t, c_t of eq. (11) at the plane's projection of (q9, v9).
  void chain_terms(const Vec9& q9, const Vec9& v9, TickTerms& out);
  // Every term of one tick at (q9, v9).
  void tick_terms(const Vec9& q9, const Vec9& v9, TickTerms& out);
  const Robot& robot() const { return *robot_; }

 private:
  void load(const Vec9& q9, const Vec9& v9);  // q, v, S and a = Ṡ v9 of (q9, v9)
  void mass_matrix(const pinocchio::Model& model, pinocchio::Data& data);  // M15, both halves

  // The robot's velocity has NV entries (checked at construction): fixed sizes let Eigen
  // unroll the small products of the velocity map.
  static constexpr int NV = 15;
  using Jacobian = Eigen::Matrix<double, 6, NV>;

  RobotPtr robot_;
  pinocchio::Data data_, chain_data_;
  Vec q_, v_, a_;
  Eigen::Matrix<double, NV, 9> S_;
  Eigen::Matrix<double, 6, 9> relative_;
  Vec6 joint2_axis_;
  pinocchio::SE3 tip_in_drone2_;
  Eigen::Matrix<double, NV, NV> M15_;
  Jacobian J6_;
  Mat9 M9_;
  Eigen::LLT<Mat4> llt4_;
  double drone_mass_;
};

}  // namespace flypar
