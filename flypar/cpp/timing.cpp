// The kernel's own timings (see timing.hpp); bench/ reports them beside the Python ones.
#include "timing.hpp"

#include <chrono>

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace flypar {

namespace {
using Clock = std::chrono::steady_clock;
double ns_since(Clock::time_point start) {
  return std::chrono::duration<double, std::nano>(Clock::now() - start).count();
}
}  // namespace

std::vector<double> time_ticks(Cascade& cascade, const Mat& states, const Vec9& b) {
  std::vector<double> out;
  out.reserve(states.rows());
  ControlOutput result;
  const Vec4 zero = Vec4::Zero();
  for (Eigen::Index k = 0; k < states.rows(); ++k) {
    const Vec9 q9 = states.row(k).segment<9>(0).transpose();
    const Vec9 v9 = states.row(k).segment<9>(9).transpose();
    const Vec4 q_p_d = states.row(k).segment<4>(18).transpose();
    const auto start = Clock::now();
    cascade.step(q9, v9, q_p_d, zero, zero, &b, nullptr, nullptr, result);
    out.push_back(ns_since(start));
  }
  return out;
}

std::vector<double> time_tick_floor(const Robot& robot, const Mat& states) {
  // the Pinocchio calls of TermsEvaluator::tick_terms, twice a load (planar, measured)
  const auto& model = robot.model;
  pinocchio::Data data(model), chain_data(robot.chain_model);
  Mat J = Mat::Zero(6, model.nv);
  std::vector<double> out;
  out.reserve(states.rows());
  for (Eigen::Index k = 0; k < states.rows(); ++k) {
    Vec q, v;
    to_pinocchio(robot, data, states.row(k).segment<9>(0).transpose(),
                 states.row(k).segment<9>(9).transpose(), q, v);
    const Vec a = Vec::Zero(model.nv);
    const auto start = Clock::now();
    for (int pass = 0; pass < 2; ++pass) {  // TermsEvaluator::load
      pinocchio::forwardKinematics(model, data, q, v);
      pinocchio::updateFramePlacement(model, data, robot.cut);
      pinocchio::updateFramePlacement(model, data, robot.tip);
      pinocchio::getFrameVelocity(model, data, robot.cut, pinocchio::LOCAL);
      pinocchio::getFrameVelocity(model, data, robot.tip, pinocchio::LOCAL);
      pinocchio::computeJointJacobians(model, data, q);
      pinocchio::getFrameJacobian(model, data, robot.cut, pinocchio::LOCAL, J);
      pinocchio::forwardKinematics(model, data, q, v, a);
      pinocchio::getFrameAcceleration(model, data, robot.cut, pinocchio::LOCAL);
      pinocchio::getFrameAcceleration(model, data, robot.tip, pinocchio::LOCAL);
    }
    // TermsEvaluator::chain_terms: J_p and its drift
    pinocchio::getJointJacobian(model, data, robot.joint1, pinocchio::LOCAL_WORLD_ALIGNED, J);
    pinocchio::getFrameJacobian(model, data, robot.cut, pinocchio::LOCAL_WORLD_ALIGNED, J);
    pinocchio::getClassicalAcceleration(model, data, robot.joint1, pinocchio::LOCAL_WORLD_ALIGNED);
    pinocchio::getFrameClassicalAcceleration(model, data, robot.cut,
                                             pinocchio::LOCAL_WORLD_ALIGNED);
    pinocchio::crba(robot.chain_model, chain_data, q);
    pinocchio::rnea(robot.chain_model, chain_data, q, v, a);
    pinocchio::getFrameJacobian(model, data, robot.drone1_com, pinocchio::LOCAL, J);
    pinocchio::getFrameJacobian(model, data, robot.drone2_com, pinocchio::LOCAL, J);
    pinocchio::crba(model, data, q);
    pinocchio::rnea(model, data, q, v, a);
    pinocchio::centerOfMass(model, data, q, v, false);
    out.push_back(ns_since(start));
  }
  return out;
}

std::vector<double> time_plant_steps(Plant& plant, const Vec9& q9, const Vec9& v9,
                                     const Vec8& rotor_forces, int repeats) {
  std::vector<double> out;
  out.reserve(repeats);
  plant.reset(q9, v9, 0.0);
  for (int k = 0; k < repeats; ++k) {
    const auto start = Clock::now();
    plant.step(rotor_forces, nullptr);
    out.push_back(ns_since(start));
  }
  return out;
}

std::vector<double> time_plant_floor(const Robot& robot, const Vec9& q9, const Vec9& v9,
                                     int repeats) {
  const auto& model = robot.model;
  pinocchio::Data data(model);
  ConstraintDatas datas;
  for (const auto& c : robot.constraints) datas.emplace_back(c);
  pinocchio::initConstraintDynamics(model, data, robot.constraints, datas);
  pinocchio::ProximalSettings prox(1e-12, 0.0, 1);
  Vec q, v;
  to_pinocchio(robot, data, q9, v9, q, v);
  const Vec tau = Vec::Zero(model.nv), step = Vec::Constant(model.nv, 1e-4);
  Vec q_next(model.nq);
  Mat J = Mat::Zero(6, model.nv);
  std::vector<double> out;
  out.reserve(repeats);
  for (int k = 0; k < repeats; ++k) {
    const auto start = Clock::now();
    for (int stage = 0; stage < 4; ++stage) {
      pinocchio::computeFrameJacobian(model, data, q, robot.drone1_com, pinocchio::LOCAL, J);
      pinocchio::constraintDynamics(model, data, q, v, tau, robot.constraints, datas, prox);
      pinocchio::integrate(model, q, step, q_next);
      pinocchio::forwardKinematics(model, data, q_next, v);  // the loop closure
      pinocchio::updateFramePlacement(model, data, robot.cut);
      pinocchio::updateFramePlacement(model, data, robot.tip);
    }
    pinocchio::integrate(model, q, step, q_next);
    pinocchio::forwardKinematics(model, data, q_next, v);
    pinocchio::forwardKinematics(model, data, q_next);  // the residual
    out.push_back(ns_since(start));
  }
  return out;
}

}  // namespace flypar
