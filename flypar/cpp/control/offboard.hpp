// The cascade split at the drones: the setpoints of a cascade tick, and both drones'
// autopilots and gyros as the simulated loop feeds them.
// Mirrors flypar/control/offboard.py (drone_setpoints, drone_attitude, drone_body_rates, Drones).
#pragma once

#include <pinocchio/math/rpy.hpp>
#include <pinocchio/spatial/explog.hpp>

#include "control/autopilot.hpp"
#include "control/cascade.hpp"

namespace flypar {

// flypar.control.autopilot.body_rates: ω (body) of Rz(yaw) Ry(pitch) Rx(roll) moving at rpy_rates.
inline Vec3 body_rates(double roll, double pitch, double yaw, const Vec3& rpy_rates) {
  return pinocchio::rpy::computeRpyJacobian(Vec3(roll, pitch, yaw), pinocchio::LOCAL) * rpy_rates;
}

// flypar.control.autopilot.quaternion_wxyz: (w, x, y, z) of a rotation, w ≥ 0.
inline Vec4 quaternion_wxyz(const Mat3& rotation) {
  const Eigen::Quaterniond q(rotation);
  const Vec4 wxyz(q.w(), q.x(), q.y(), q.z());
  return q.w() < 0.0 ? Vec4(-wxyz) : wxyz;
}

// drone_setpoints: both drones' setpoints of a cascade tick; `lead` the attitude gains (or null).
inline void drone_setpoints(const ControlOutput& out, const Mixer& mixer, SetpointLevel level,
                            const Vec3* lead, Setpoint setpoints[2]) {
  const double psi = out.attitude_desired[0], theta = out.attitude_desired[1];
  const Vec4& rate = out.attitude_rate_desired;  // [ψ̇, θ̇, φ̇1, φ̇2]
  for (int i = 0; i < 2; ++i) {
    const Vec4 wrench = mixer.matrix * out.rotor_forces.segment<4>(4 * i);  // [f_z, τx, τy, τz]
    const double roll = out.attitude_desired[2 + i];
    Mat3 rotation = pinocchio::rpy::rpyToMatrix(roll, theta, psi);
    const Vec3 omega = body_rates(roll, theta, psi, Vec3(rate[2 + i], rate[1], rate[0]));
    if (level == SetpointLevel::attitude && lead != nullptr)
      rotation = rotation * pinocchio::exp3(Vec3(omega.cwiseQuotient(*lead)));
    Setpoint& sp = setpoints[i];
    sp.level = level;
    sp.attitude = quaternion_wxyz(rotation);
    sp.body_rates = omega;
    sp.thrust = wrench[0];
    sp.torque = wrench.tail<3>();
  }
}

// The autopilot columns of the log (flypar.sim.log.AUTOPILOT_COLUMNS), rows of both drones.
struct AutopilotColumns {
  double *setpoint_attitude = nullptr, *setpoint_rates = nullptr, *setpoint_thrust = nullptr;
  double *setpoint_torque = nullptr, *autopilot_rates = nullptr,
         *autopilot_rate_setpoint = nullptr;
  double *autopilot_integral = nullptr, *autopilot_torque = nullptr, *gyro_readings = nullptr;
};

// flypar.control.offboard.gyro_rates: the rates of q9 both drones' gyros measure (NaN: none).
inline Vec9 gyro_rates(const Vec9& q9, const Vec3 readings[2]) {
  Vec9 rates = Vec9::Constant(std::nan(""));
  Vec2 pitch_yaw = Vec2::Zero();
  for (int i = 0; i < 2; ++i) {
    const int roll = i == 0 ? PHI1 : PHI2;
    const Mat3 J =
        pinocchio::rpy::computeRpyJacobian(Vec3(q9[roll], q9[THETA], q9[PSI]), pinocchio::LOCAL);
    const Vec3 solved = J.partialPivLu().solve(readings[i]);
    rates[roll] = solved[0];
    pitch_yaw += 0.5 * solved.tail<2>();
  }
  rates[THETA] = pitch_yaw[0];
  rates[PSI] = pitch_yaw[1];
  return rates;
}

// flypar.control.offboard.Drones: both autopilots and gyros, each control period.
class Drones {
 public:
  Drones(Autopilot& first, Autopilot& second, SetpointLevel level, int ticks, const Vec3* lead,
         const Vec3& gyro_bias, double gyro_noise, const double* draws_first,
         const double* draws_second, const AutopilotColumns& columns)
      : autopilots_{&first, &second},
        level_(level),
        ticks_(ticks),
        has_lead_(lead != nullptr),
        lead_(lead != nullptr ? *lead : Vec3::Ones()),
        bias_(gyro_bias),
        noise_(gyro_noise),
        draws_{draws_first, draws_second},
        columns_(columns) {}

  bool due(int k) const { return k % ticks_ == 0; }
  int ticks() const { return ticks_; }
  // Drones.send (with OffboardController.control's drone_setpoints)
  void send(const ControlOutput& out, const Mixer& mixer) {
    drone_setpoints(out, mixer, level_, has_lead_ ? &lead_ : nullptr, setpoints_);
    sum_.setZero();
    count_ = 0;
  }
  // Drones.reported_forces: false at the torque level or before a period has ended.
  bool reported(Vec8& mean) const {
    if (level_ == SetpointLevel::torque || count_ == 0) return false;
    mean = sum_ / count_;
    return true;
  }
  // Drones.step: one control period of both autopilots at the true state.
  Vec8 step(const Vec9& q9, const Vec9& v9) {
    Vec8 forces;
    for (int i = 0; i < 2; ++i) {
      Autopilot& a = *autopilots_[i];
      const int roll_index = i == 0 ? PHI1 : PHI2;
      if (a.k() % a.config().rate_ticks == 0) {  // the gyro is read by the rate loop
        Vec3 reading = body_rates(q9[roll_index], q9[THETA], q9[PSI],
                                  Vec3(v9[roll_index], v9[THETA], v9[PSI])) +
                       bias_;
        if (noise_ > 0.0) {
          const double* z = draws_[i] + 3 * static_cast<std::ptrdiff_t>(a.k() / a.config().rate_ticks);
          reading += noise_ * Vec3(z[0], z[1], z[2]);
        }
        readings_[i] = reading;
        read_ = true;
        read_at_ = tick_;
      }
      const Mat3 attitude = pinocchio::rpy::rpyToMatrix(q9[roll_index], q9[THETA], q9[PSI]);
      forces.segment<4>(4 * i) = a.step(attitude, readings_[i], setpoints_[i]);
    }
    sum_ += forces;
    ++count_;
    ++tick_;
    return forces;
  }
  const Vec3* readings() const { return readings_; }
  bool read() const { return read_; }
  int read_at() const { return read_at_; }  // the tick the gyros were last read at
  // Drones.record: the setpoints and the autopilots' state into row k of the columns.
  void record(int k) const {
    const AutopilotColumns& c = columns_;
    for (int i = 0; i < 2; ++i) {
      const std::ptrdiff_t r = 2 * static_cast<std::ptrdiff_t>(k) + i;
      const Setpoint& sp = setpoints_[i];
      const Autopilot& a = *autopilots_[i];
      Eigen::Map<Vec4>(c.setpoint_attitude + 4 * r) = sp.attitude;
      Eigen::Map<Vec3>(c.setpoint_rates + 3 * r) = sp.body_rates;
      c.setpoint_thrust[r] = sp.thrust;
      Eigen::Map<Vec3>(c.setpoint_torque + 3 * r) = sp.torque;
      Eigen::Map<Vec3>(c.autopilot_rates + 3 * r) = a.rates();
      Eigen::Map<Vec3>(c.autopilot_rate_setpoint + 3 * r) = a.rate_setpoint();
      Eigen::Map<Vec3>(c.autopilot_integral + 3 * r) = a.integral();
      Eigen::Map<Vec3>(c.autopilot_torque + 3 * r) = a.torque();
      Eigen::Map<Vec3>(c.gyro_readings + 3 * r) = readings_[i];
    }
  }

 private:
  Autopilot* autopilots_[2];
  SetpointLevel level_;
  int ticks_;
  bool has_lead_;
  Vec3 lead_;
  Vec3 bias_;
  double noise_;
  const double* draws_[2];
  AutopilotColumns columns_;
  Setpoint setpoints_[2];
  Vec3 readings_[2] = {Vec3::Zero(), Vec3::Zero()};
  Vec8 sum_ = Vec8::Zero();
  int count_ = 0;
  bool read_ = false;
  int read_at_ = 0, tick_ = 0;
};

}  // namespace flypar
