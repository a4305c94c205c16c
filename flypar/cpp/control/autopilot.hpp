// One drone's own flight controller: attitude loop, body-rate loop and mixer.
// Mirrors flypar/control/autopilot.py (Autopilot); the gains, the ticks and the filters'
// sections come from there (flypar.engine.CompiledAutopilot).
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "control/filters.hpp"
#include "robot/allocation.hpp"

namespace flypar {

using Mat3 = Eigen::Matrix3d;

// Setpoint.level
enum class SetpointLevel { attitude = 0, rates = 1, torque = 2 };

// flypar.control.autopilot.Setpoint
struct Setpoint {
  SetpointLevel level = SetpointLevel::torque;
  Vec4 attitude = Vec4(1.0, 0.0, 0.0, 0.0);  // (w, x, y, z), body to world
  Vec3 body_rates = Vec3::Zero();            // rad/s, body
  double thrust = 0.0;                       // N
  Vec3 torque = Vec3::Zero();                // N·m, body
};

struct AutopilotConfig {
  int attitude_ticks = 4, rate_ticks = 2;  // control periods per loop period
  double rate_dt = 2e-3;                   // the rate loop's period (s)
  Vec3 k_att = Vec3(6.5, 6.5, 2.8), k_p = Vec3::Zero(), k_i = Vec3::Zero(), k_d = Vec3::Zero();
  Vec3 integrator_limit = Vec3::Zero(), max_rates = Vec3::Zero(), inertia = Vec3::Ones();
  double yaw_weight = 2.8 / 6.5, yaw_torque_limit = 0.3;
  Eigen::MatrixXd gyro_sections, d_sections;  // the 2nd-order low-passes (one section each)
  Mixer mixer;
};

class Autopilot {
 public:
  explicit Autopilot(const AutopilotConfig& config)
      : c_(config), gyro_filter_(config.gyro_sections), d_filter_(config.d_sections) {
    reset();
  }

  void reset() {
    k_ = 0;
    rate_setpoint_.setZero();
    integral_.setZero();
    rates_.setZero();
    torque_.setZero();
    rotor_forces_.setZero();
    started_ = false;
  }

  // Autopilot.step: the loops whose period falls on this control period, then the forces.
  const Vec4& step(const Mat3& attitude, const Vec3& gyro, const Setpoint& sp) {
    const int k = k_++;
    if (sp.level == SetpointLevel::torque) {
      if (k % c_.rate_ticks == 0) {
        filter_gyro(gyro);  // the rate loop is bypassed, its gyro still filtered
        torque_ = sp.torque;
        rotor_forces_ = mix(sp.thrust, torque_);
      }
      return rotor_forces_;
    }
    if (k % c_.attitude_ticks == 0) {
      rate_setpoint_ = attitude_loop(attitude, sp.attitude);
      if (sp.level == SetpointLevel::rates) rate_setpoint_ = clip_rates(rate_setpoint_ + sp.body_rates);
      else rate_setpoint_ = clip_rates(rate_setpoint_);
    }
    if (k % c_.rate_ticks == 0) {
      torque_ = rate_loop(gyro, rate_setpoint_);
      rotor_forces_ = mix(sp.thrust, torque_);
    }
    return rotor_forces_;
  }

  // Autopilot.attitude_loop before its feedforward and bound: K ⊙ 2 vec(q_e), the tilt first.
  Vec3 attitude_loop(const Mat3& attitude, const Vec4& desired) const {
    const Eigen::Quaterniond q(attitude);
    Eigen::Quaterniond q_d(desired[0], desired[1], desired[2], desired[3]);
    q_d.normalize();
    const Vec3 e_z = attitude.col(2), e_z_d = q_d.toRotationMatrix().col(2);
    const Eigen::Quaterniond q_red = Eigen::Quaterniond::FromTwoVectors(e_z, e_z_d) * q;
    const Eigen::Quaterniond mix = q_red.conjugate() * q_d;
    double mw = std::clamp(mix.w(), -1.0, 1.0), mz = std::clamp(mix.z(), -1.0, 1.0);
    if (mw < 0.0) {
      mw = -mw;
      mz = -mz;
    }
    const double half = c_.yaw_weight * std::atan2(mz, mw);
    const Eigen::Quaterniond q_target =
        q_red * Eigen::Quaterniond(std::cos(half), 0.0, 0.0, std::sin(half));
    const Eigen::Quaterniond error = q.conjugate() * q_target;
    const double sign = error.w() >= 0.0 ? 1.0 : -1.0;
    return c_.k_att.cwiseProduct(2.0 * sign * Vec3(error.x(), error.y(), error.z()));
  }

  // Autopilot.rate_loop: the PID on the filtered gyro.
  // Autopilot._filter_gyro: the reading into rates(); the D term's filtered ω̇.
  Vec3 filter_gyro(const Vec3& gyro) {
    if (!started_) {
      gyro_filter_.reset(gyro);
      d_filter_.reset(Vec3::Zero());
      previous_rates_ = gyro;
      started_ = true;
    }
    rates_ = gyro_filter_(gyro);
    const Vec3 acceleration = d_filter_((rates_ - previous_rates_) / c_.rate_dt);
    previous_rates_ = rates_;
    return acceleration;
  }

  Vec3 rate_loop(const Vec3& gyro, const Vec3& rate_setpoint) {
    const Vec3 acceleration = filter_gyro(gyro);
    const Vec3 error = rate_setpoint - rates_;
    integral_ = (integral_ + c_.inertia.cwiseProduct(c_.k_i).cwiseProduct(error) * c_.rate_dt)
                    .cwiseMax(-c_.integrator_limit)
                    .cwiseMin(c_.integrator_limit);
    Vec3 torque = c_.inertia.cwiseProduct(c_.k_p.cwiseProduct(error) - c_.k_d.cwiseProduct(acceleration)) +
                  integral_;
    torque[2] = std::min(c_.yaw_torque_limit, std::max(-c_.yaw_torque_limit, torque[2]));
    return torque;
  }

  // Autopilot.mix: the four rotor forces, the yaw giving way first (the plant clips the rest).
  Vec4 mix(double thrust, const Vec3& torque) const {
    const Vec4 forces = c_.mixer.inverse * Vec4(thrust, torque[0], torque[1], torque[2]);
    Vec8 both;
    both << forces, forces;
    return c_.mixer.yaw_gives_way(both).head<4>();
  }

  int k() const { return k_; }
  const Vec3& rate_setpoint() const { return rate_setpoint_; }
  const Vec3& integral() const { return integral_; }
  const Vec3& rates() const { return rates_; }
  const Vec3& torque() const { return torque_; }
  const Vec4& rotor_forces() const { return rotor_forces_; }
  const AutopilotConfig& config() const { return c_; }

 private:
  Vec3 clip_rates(const Vec3& rates) const {
    return rates.cwiseMax(-c_.max_rates).cwiseMin(c_.max_rates);
  }

  AutopilotConfig c_;
  LowPass<3> gyro_filter_, d_filter_;
  int k_ = 0;
  bool started_ = false;
  Vec3 rate_setpoint_, integral_, rates_, torque_, previous_rates_ = Vec3::Zero();
  Vec4 rotor_forces_;
};

}  // namespace flypar
