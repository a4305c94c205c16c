// Mirrors flypar/world/plant.py: Plant.reset, step, _advance, _stage, _dexp_inverse,
// generalized_force, acceleration, contact_force.
#include "world/plant.hpp"

#include <cmath>
#include <sstream>

#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/spatial/explog.hpp>

namespace flypar {

namespace {
constexpr double RESIDUAL_BOUND = 1e-6;  // flypar.world.plant.RESIDUAL_BOUND (m, rad)
}

Plant::Plant(RobotPtr robot, double dt, int substeps, Scheme scheme, Mixer mixer, Walls walls)
    : robot_(std::move(robot)),
      data_(robot_->model),
      prox_(1e-12, 0.0, 1),  // μ = 0, one iteration: the exact solution
      dt_(dt),
      substeps_(substeps),
      scheme_(scheme),
      mixer_(mixer),
      walls_(std::move(walls)) {
  const Robot& r = *robot_;
  const Indices& i = r.idx;
  for (const auto& c : r.constraints) constraint_datas_.emplace_back(c);
  pinocchio::initConstraintDynamics(r.model, data_, r.constraints, constraint_datas_);
  for (int k = 0; k < 6; ++k) independent_[k] = i.root_v + k;
  independent_[6] = i.joint1_v;
  independent_[7] = i.joint3_v;
  independent_[8] = i.joint2_v;
  external_frames_[0] = r.tool;
  external_frames_[1] = r.drone1_com;
  external_frames_[2] = r.drone2_com;
  tau_.setZero(r.nv());
  step_.setZero(r.nv());
  J_.setZero(6, r.nv());
  Vec9 q9;
  q9 << 0.0, 0.0, 1.5, 0.0, 0.0, M_PI / 3, M_PI / 3, 0.0, 0.0;  // default_configuration()
  reset(q9, Vec9::Zero(), 0.0);
}

void Plant::set_rotor_lag(double decay, double mean_weight) {
  lag.on = true;
  lag.decay = decay;
  lag.mean_weight = mean_weight;
  lag.reset();
}

void Plant::reset(const Vec9& q9, const Vec9& v9, double t) {
  to_pinocchio(*robot_, data_, q9, v9, q_, v_);
  paper_valid_ = false;
  residual = loop_residual(*robot_, data_, q_);
  time = t;
  lag.reset();
}

void Plant::reset_pinocchio(const Vec& q, const Vec& v, double t) {
  q_ = q;
  v_ = v;
  close_loop(*robot_, data_, q_, v_);
  paper_valid_ = false;
  residual = loop_residual(*robot_, data_, q_);
  time = t;
}

void Plant::paper_state(Vec9& q9, Vec9& v9) {
  if (!paper_valid_) {
    from_pinocchio(*robot_, q_, v_, q9_, v9_);
    paper_valid_ = true;
  }
  q9 = q9_;
  v9 = v9_;
}

Vec3 Plant::contact_force() {
  if (walls_.empty()) return Vec3::Zero();
  const Robot& r = *robot_;
  pinocchio::computeJointJacobians(r.model, data_, q_);
  const Vec3 p = pinocchio::updateFramePlacement(r.model, data_, r.tool).translation();
  J_.setZero();
  pinocchio::getFrameJacobian(r.model, data_, r.tool, pinocchio::LOCAL_WORLD_ALIGNED, J_);
  return flypar::contact_force(walls_, p, J_.topRows<3>() * v_);
}

double Plant::energy() {
  const Robot& r = *robot_;
  const double kinetic = pinocchio::computeKineticEnergy(r.model, data_, q_, v_);
  return kinetic + pinocchio::computePotentialEnergy(r.model, data_, q_);
}

void Plant::generalized_force(const Vec& q, const Vec& v, const Eigen::Matrix<double, 2, 6>& w,
                              const Eigen::Matrix3d* external) {
  const Robot& r = *robot_;
  const auto& model = r.model;
  J_.setZero();
  if (external == nullptr && walls_.empty()) {
    pinocchio::computeFrameJacobian(model, data_, q, r.drone1_com, pinocchio::LOCAL, J_);
  } else {
    pinocchio::computeJointJacobians(model, data_, q);
    pinocchio::getFrameJacobian(model, data_, r.drone1_com, pinocchio::LOCAL, J_);
  }
  tau_.noalias() = J_.transpose() * w.row(0).transpose();
  tau_.segment<6>(r.idx.drone2_v) += w.row(1).transpose();  // drone 2's frame is its CoM's
  if (!walls_.empty()) {
    const Vec3 p = pinocchio::updateFramePlacement(model, data_, r.tool).translation();
    J_.setZero();
    pinocchio::getFrameJacobian(model, data_, r.tool, pinocchio::LOCAL_WORLD_ALIGNED, J_);
    const Vec3 force = flypar::contact_force(walls_, p, J_.topRows<3>() * v);
    if ((force.array() != 0.0).any()) tau_.noalias() += J_.topRows<3>().transpose() * force;
  }
  if (external != nullptr) {
    for (int k = 0; k < 3; ++k) {
      const Vec3 force = external->row(k).transpose();
      if (!(force.array() != 0.0).any()) continue;
      J_.setZero();
      pinocchio::getFrameJacobian(model, data_, external_frames_[k],
                                  pinocchio::LOCAL_WORLD_ALIGNED, J_);
      tau_.noalias() += J_.topRows<3>().transpose() * force;
    }
  }
}

const Vec& Plant::acceleration(const Vec& q, const Vec& v, const Eigen::Matrix<double, 2, 6>& w,
                               const Eigen::Matrix3d* external) {
  generalized_force(q, v, w, external);
  return pinocchio::constraintDynamics(robot_->model, data_, q, v, tau_, robot_->constraints,
                                       constraint_datas_, prox_);
}

Vec9 Plant::independent(const Vec& x) const {
  Vec9 out;
  for (int k = 0; k < 9; ++k) out[k] = x[independent_[k]];
  return out;
}

void Plant::stage(const Vec& q0, const Vec9& theta, const Vec9& v_ind, Vec& q, Vec& v) {
  for (int k = 0; k < 9; ++k) step_[independent_[k]] = theta[k];
  q.resize(robot_->nq());
  pinocchio::integrate(robot_->model, q0, step_, q);
  v.setZero(robot_->nv());
  for (int k = 0; k < 9; ++k) v[independent_[k]] = v_ind[k];
  close_loop(*robot_, data_, q, v);
}

Vec9 Plant::dexp_inverse(const Vec9& theta, const Vec9& v_ind) const {
  // dIntegrate on the free-flyer is Jexp6(θ) (the identity on the revolute joints),
  // solved by LU: Jlog6(exp6(θ)) would lose six digits at the θ of one step.
  Vec9 rate = v_ind;
  Eigen::Matrix<double, 6, 6> J;
  pinocchio::Jexp6(pinocchio::Motion(Vec6(theta.head<6>())), J);
  rate.head<6>() = J.partialPivLu().solve(v_ind.head<6>());
  return rate;
}

std::optional<PlantFailure> Plant::advance(double h, const Eigen::Matrix<double, 2, 6>& w,
                                           const Eigen::Matrix3d* external) {
  const Vec q0 = q_, v0 = v_;
  const Vec9 u0 = independent(v0);
  const Vec9 a1 = independent(acceleration(q0, v0, w, external));
  Vec9 theta, u;
  Vec qs, vs;
  if (scheme_ == Scheme::Euler) {  // semi-implicit: new velocity, then position
    u = u0 + h * a1;
    theta = h * u;
  } else if (scheme_ == Scheme::RK2) {  // Munthe-Kaas midpoint
    const Vec9 half = 0.5 * h * u0;
    stage(q0, half, u0 + 0.5 * h * a1, qs, vs);
    const Vec9 a2 = independent(acceleration(qs, vs, w, external));
    theta = h * dexp_inverse(half, independent(vs));
    u = u0 + h * a2;
  } else {  // RK4, Munthe-Kaas (or naive: no dexp⁻¹ correction)
    const bool naive = scheme_ == Scheme::RK4Naive;
    const Vec9 k1 = u0;
    stage(q0, 0.5 * h * k1, u0 + 0.5 * h * a1, qs, vs);
    const Vec9 a2 = independent(acceleration(qs, vs, w, external));
    const Vec9 k2 = naive ? independent(vs) : dexp_inverse(0.5 * h * k1, independent(vs));
    stage(q0, 0.5 * h * k2, u0 + 0.5 * h * a2, qs, vs);
    const Vec9 a3 = independent(acceleration(qs, vs, w, external));
    const Vec9 k3 = naive ? independent(vs) : dexp_inverse(0.5 * h * k2, independent(vs));
    stage(q0, h * k3, u0 + h * a3, qs, vs);
    const Vec9 a4 = independent(acceleration(qs, vs, w, external));
    const Vec9 k4 = naive ? independent(vs) : dexp_inverse(h * k3, independent(vs));
    theta = h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    u = u0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }
  stage(q0, theta, u, qs, vs);
  if (!std::isfinite(qs.sum() + vs.sum()))
    return PlantFailure{"nan", "the plant's state became NaN or infinite", time};
  q_ = qs;
  v_ = vs;
  paper_valid_ = false;
  time += h;
  return std::nullopt;
}

std::optional<PlantFailure> Plant::integrate(const Eigen::Matrix<double, 2, 6>& w,
                                             const Eigen::Matrix3d* external) {
  if (external != nullptr && !(external->array() != 0.0).any()) external = nullptr;
  const double h = dt_ / substeps_;
  for (int k = 0; k < substeps_; ++k) {
    auto failure = advance(h, w, external);
    if (failure) return failure;
  }
  residual = loop_residual(*robot_, data_, q_);
  if (residual > RESIDUAL_BOUND) {
    std::ostringstream message;
    message.precision(3);
    message << "loop-closure residual " << residual << " exceeds " << RESIDUAL_BOUND;
    return PlantFailure{"loop_residual", message.str(), time};
  }
  return std::nullopt;
}

std::optional<PlantFailure> Plant::step(const Vec8& rotor_forces,
                                        const Eigen::Matrix3d* external) {
  clipped = mixer_.clip(rotor_forces);
  excess = rotor_forces - clipped;
  applied = lag.on ? lag.step(clipped) : clipped;
  return integrate(mixer_.wrenches(applied), external);
}

std::optional<PlantFailure> Plant::step_wrenches(const Eigen::Matrix<double, 2, 6>& wrenches,
                                                 const Eigen::Matrix3d* external) {
  excess.setZero();
  return integrate(wrenches, external);
}

}  // namespace flypar
