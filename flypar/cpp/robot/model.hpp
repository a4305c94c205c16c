// The robot in Pinocchio: loading, the loop constraint and the paper's coordinates.
// Mirrors flypar/robot/model.py (RobotModel, RobotModel.to_pinocchio, RobotModel.close_loop,
// RobotModel.from_pinocchio, RobotModel.unchecked_residual).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <pinocchio/algorithm/contact-info.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

namespace flypar {

using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Vec5 = Eigen::Matrix<double, 5, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec8 = Eigen::Matrix<double, 8, 1>;
using Vec9 = Eigen::Matrix<double, 9, 1>;
using Mat4 = Eigen::Matrix4d;
using Mat9 = Eigen::Matrix<double, 9, 9>;

// Index of each paper coordinate in q9 (flypar.robot.model.X ... PHI2).
enum Coordinate : int { X = 0, Y, Z, PSI, THETA, PHI, Q21, PHI1, PHI2 };
// q_p = [y, z, φ, q21] and q_a = [ψ, θ, φ1, φ2] (flypar.robot.model.Q_P, Q_A).
constexpr int Q_P[4] = {Y, Z, PHI, Q21};
constexpr int Q_A[4] = {PSI, THETA, PHI1, PHI2};

using ConstraintModels = std::vector<pinocchio::RigidConstraintModel>;
using ConstraintDatas = std::vector<pinocchio::RigidConstraintData>;

// Where each joint sits in Pinocchio's q (17) and v (15): flypar.robot.model._Indices.
struct Indices {
  int root_q, root_v, joint1_q, joint1_v, joint3_q, joint3_v;
  int drone2_q, drone2_v, joint2_q, joint2_v;
};

// The robot built from the URDF text flypar.robot.urdf.urdf_string generates (flypar.robot.model.RobotModel).
struct Robot {
  Robot(const std::string& urdf_xml, double gravity, double drone_mass);

  pinocchio::Model model;
  pinocchio::Model chain_model;  // the same model with massless drones (paper §3.2)
  ConstraintModels constraints;  // the 6D weld of link2_cut to link2_tip
  Indices idx{};
  pinocchio::FrameIndex tool = 0, drone1_com = 0, drone2_com = 0, cut = 0, tip = 0;
  pinocchio::JointIndex joint1 = 0;
  Eigen::Matrix<double, 3, 9> joint_angle_map;  // [①, ③, ②] = map q9
  double gravity = 9.81;     // m/s²
  double drone_mass = 0.0;   // kg, m_d

  int nq() const { return model.nq; }
  int nv() const { return model.nv; }
};
using RobotPtr = std::shared_ptr<const Robot>;

// Robot.to_pinocchio: q (17) and v (15) of (q9, v9), the loop closed exactly.
void to_pinocchio(const Robot& robot, pinocchio::Data& data, const Vec9& q9, const Vec9& v9,
                  Vec& q, Vec& v);
// Robot.close_loop: drone 2's free-flyer placed (and moved) so that the weld holds.
void close_loop(const Robot& robot, pinocchio::Data& data, Vec& q, Vec& v);
// Robot.from_pinocchio: (q9, v9) read from tree A and joint ②.
void from_pinocchio(const Robot& robot, const Vec& q, const Vec& v, Vec9& q9, Vec9& v9);
// Robot.unchecked_residual: max |log6(cut_a⁻¹ cut_b)| (m, rad).
double loop_residual(const Robot& robot, pinocchio::Data& data, const Vec& q);

}  // namespace flypar
