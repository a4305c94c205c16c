// Mirrors flypar/robot/model.py: RobotModel.__init__, to_pinocchio, close_loop, from_pinocchio,
// unchecked_residual.
#include "robot/model.hpp"

#include <stdexcept>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/math/rpy.hpp>
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/spatial/explog.hpp>

namespace flypar {

namespace {

pinocchio::JointIndex joint_id(const pinocchio::Model& model, const std::string& name) {
  if (!model.existJointName(name)) throw std::invalid_argument("the URDF has no joint " + name);
  return model.getJointId(name);
}

pinocchio::FrameIndex frame_id(const pinocchio::Model& model, const std::string& name) {
  if (!model.existFrame(name)) throw std::invalid_argument("the URDF has no frame " + name);
  return model.getFrameId(name);
}

// q's 7 entries of an SE(3) placement [x, y, z, qx, qy, qz, qw] (pin.SE3ToXYZQUAT).
void set_xyzquat(const pinocchio::SE3& placement, Vec& q, int at) {
  q.segment<3>(at) = placement.translation();
  q.segment<4>(at + 3) = Eigen::Quaterniond(placement.rotation()).coeffs();
}

}  // namespace

Robot::Robot(const std::string& urdf_xml, double gravity_, double drone_mass_)
    : gravity(gravity_), drone_mass(drone_mass_) {
  pinocchio::urdf::buildModelFromXML(urdf_xml, model);
  model.gravity.linear(Vec3(0.0, 0.0, -gravity));
  const auto root = joint_id(model, "link1_floating");
  joint1 = joint_id(model, "joint1");
  const auto joint3 = joint_id(model, "joint3");
  const auto drone2 = joint_id(model, "drone2_floating");
  const auto joint2 = joint_id(model, "joint2");
  idx = Indices{model.idx_qs[root],   model.idx_vs[root],   model.idx_qs[joint1],
                model.idx_vs[joint1], model.idx_qs[joint3], model.idx_vs[joint3],
                model.idx_qs[drone2], model.idx_vs[drone2], model.idx_qs[joint2],
                model.idx_vs[joint2]};
  tool = frame_id(model, "tool");
  drone1_com = frame_id(model, "drone1_com");
  drone2_com = frame_id(model, "drone2_com");
  cut = frame_id(model, "link2_cut");
  tip = frame_id(model, "link2_tip");
  const auto& cut_a = model.frames[cut];
  const auto& cut_b = model.frames[tip];
  pinocchio::RigidConstraintModel weld(pinocchio::CONTACT_6D, model, cut_a.parentJoint,
                                       cut_a.placement, cut_b.parentJoint, cut_b.placement,
                                       pinocchio::LOCAL);
  weld.name = "loop_closure_joint2";
  constraints.push_back(weld);
  chain_model = model;
  chain_model.inertias[joint1] = pinocchio::Inertia::Zero();
  chain_model.inertias[drone2] = pinocchio::Inertia::Zero();
  joint_angle_map.setZero();
  joint_angle_map(0, PHI1) = 1.0;  // joint ① angle = φ1 − φ
  joint_angle_map(0, PHI) = -1.0;
  joint_angle_map(1, Q21) = 1.0;  // joint ③ angle = q21
  joint_angle_map(2, PHI2) = 1.0;  // joint ② angle = φ2 − φ − q21
  joint_angle_map(2, PHI) = -1.0;
  joint_angle_map(2, Q21) = -1.0;
}

void to_pinocchio(const Robot& robot, pinocchio::Data& data, const Vec9& q9, const Vec9& v9,
                  Vec& q, Vec& v) {
  const Indices& i = robot.idx;
  q = pinocchio::neutral(robot.model);
  const Eigen::Matrix3d R = pinocchio::rpy::rpyToMatrix(q9[PHI], q9[THETA], q9[PSI]);
  set_xyzquat(pinocchio::SE3(R, q9.head<3>()), q, i.root_q);
  const Vec3 angles = robot.joint_angle_map * q9;
  q[i.joint1_q] = angles[0];
  q[i.joint3_q] = angles[1];
  q[i.joint2_q] = angles[2];
  v.setZero(robot.nv());
  v.segment<3>(i.root_v) = R.transpose() * v9.head<3>();  // body-frame linear velocity
  const Vec3 rpy(q9[PHI], q9[THETA], q9[PSI]);
  const Vec3 rpy_dot(v9[PHI], v9[THETA], v9[PSI]);
  v.segment<3>(i.root_v + 3) = pinocchio::rpy::computeRpyJacobian(rpy) * rpy_dot;  // body ω
  const Vec3 rates = robot.joint_angle_map * v9;
  v[i.joint1_v] = rates[0];
  v[i.joint3_v] = rates[1];
  v[i.joint2_v] = rates[2];
  close_loop(robot, data, q, v);
}

void close_loop(const Robot& robot, pinocchio::Data& data, Vec& q, Vec& v) {
  const Indices& i = robot.idx;
  const auto& model = robot.model;
  // drone 2 at rest at the identity: then link2_tip's placement is the one in its frame
  q.segment<7>(i.drone2_q) << 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  v.segment<6>(i.drone2_v).setZero();
  pinocchio::forwardKinematics(model, data, q, v);
  const pinocchio::SE3 cut = pinocchio::updateFramePlacement(model, data, robot.cut);
  const pinocchio::SE3 tip_in_drone2 = pinocchio::updateFramePlacement(model, data, robot.tip);
  set_xyzquat(cut * tip_in_drone2.inverse(), q, i.drone2_q);
  // v_cut = Ad(tip→drone2)⁻¹ v_drone2 + (joint ②'s own motion), all in the cut frame
  const pinocchio::Motion v_cut =
      pinocchio::getFrameVelocity(model, data, robot.cut, pinocchio::LOCAL);
  const pinocchio::Motion v_joint2 =
      pinocchio::getFrameVelocity(model, data, robot.tip, pinocchio::LOCAL);
  v.segment<6>(i.drone2_v) = tip_in_drone2.act(v_cut - v_joint2).toVector();
}

void from_pinocchio(const Robot& robot, const Vec& q, const Vec& v, Vec9& q9, Vec9& v9) {
  const Indices& i = robot.idx;
  const Eigen::Quaterniond quat(q[i.root_q + 6], q[i.root_q + 3], q[i.root_q + 4],
                                q[i.root_q + 5]);
  const Eigen::Matrix3d R = quat.toRotationMatrix();
  const Vec3 rpy = pinocchio::rpy::matrixToRpy(R);  // roll, pitch, yaw
  const double q21 = q[i.joint3_q];
  q9 << q[i.root_q], q[i.root_q + 1], q[i.root_q + 2], rpy[2], rpy[1], rpy[0], q21,
      rpy[0] + q[i.joint1_q], rpy[0] + q21 + q[i.joint2_q];
  const Vec3 rpy_dot =
      pinocchio::rpy::computeRpyJacobianInverse(rpy) * v.segment<3>(i.root_v + 3);
  const double roll_dot = rpy_dot[0];
  const double q21_dot = v[i.joint3_v];
  v9.head<3>() = R * v.segment<3>(i.root_v);
  v9.tail<6>() << rpy_dot[2], rpy_dot[1], roll_dot, q21_dot, roll_dot + v[i.joint1_v],
      roll_dot + q21_dot + v[i.joint2_v];
}

double loop_residual(const Robot& robot, pinocchio::Data& data, const Vec& q) {
  pinocchio::forwardKinematics(robot.model, data, q);
  const pinocchio::SE3 a = pinocchio::updateFramePlacement(robot.model, data, robot.cut);
  const pinocchio::SE3 b = pinocchio::updateFramePlacement(robot.model, data, robot.tip);
  return pinocchio::log6(a.actInv(b)).toVector().cwiseAbs().maxCoeff();
}

}  // namespace flypar
