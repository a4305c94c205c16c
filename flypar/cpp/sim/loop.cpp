// Mirrors flypar/sim/loop.py: SimulationLoop.step (tick, then advance or last_row), and
// flypar/envs/episode.py: PythonEpisode (a held action, its reward and observation).
#include "sim/loop.hpp"

#include <algorithm>
#include <cmath>

namespace flypar {

namespace {
template <int N>
Eigen::Map<Eigen::Matrix<double, N, 1>> row(double* column, int k) {
  return Eigen::Map<Eigen::Matrix<double, N, 1>>(column + static_cast<std::ptrdiff_t>(k) * N);
}
// _effector_error: the tool's distance (m) from its desired (0, y^d, z^d).
double tool_error(const Vec9& q9, const Vec4& desired) {
  return std::sqrt(q9[X] * q9[X] + (q9[Y] - desired[0]) * (q9[Y] - desired[0]) +
                   (q9[Z] - desired[1]) * (q9[Z] - desired[1]));
}
template <int N>
Eigen::Map<const Eigen::Matrix<double, N, 1>> row(const double* column, int k) {
  return Eigen::Map<const Eigen::Matrix<double, N, 1>>(column +
                                                      static_cast<std::ptrdiff_t>(k) * N);
}
}  // namespace

Loop::Loop(Cascade& cascade, Estimator& estimator, Plant& plant, const LoopInputs& inputs,
           const LogColumns& log, int n, PushTask* task)
    : cascade_(cascade),
      estimator_(estimator),
      plant_(plant),
      in_(inputs),
      log_(log),
      n_(n),
      task_(task) {}

bool Loop::out_of_bounds(int k, const Vec9& q9, const Vec4& desired, double& error) {
  error = tool_error(q9, desired);
  if (error > in_.divergence_bound) {
    failure_ = LoopFailure{k, "tracking_error", "", error};
    return true;
  }
  const bool planned = in_.crossing != nullptr && in_.crossing[5 * k] > 0.0;  // crosses here
  if (!planned && std::abs(std::sin(q9[Q21])) < in_.singularity_threshold) {
    failure_ = LoopFailure{k, "singularity", "", q9[Q21]};
    return true;
  }
  return false;
}

int Loop::run(int begin, int end) {
  for (int k = begin; k < end && k <= n_; ++k) {
    if (!tick(k)) return k + 1;
    if (task_ != nullptr && task_->finished(k * in_.dt)) n_ = k;
    if (k < n_) {
      if (!advance(k)) return k + 1;
    } else {
      last_row(k);
    }
  }
  return std::min(end, n_ + 1);
}

bool Loop::tick(int k) {
  const double t = k * in_.dt;
  Vec9 q9, v9;
  plant_.paper_state(q9, v9);
  const auto reference = row<12>(in_.reference, k);
  Vec4 desired = reference.head<4>(), rate = reference.segment<4>(4);
  Vec4 acceleration = reference.tail<4>();
  double error = 0.0;
  if (task_ == nullptr && out_of_bounds(k, q9, desired, error)) return false;
  if (drones_ != nullptr && !drones_->due(k)) {
    held_tick(k, q9, v9, desired, error);
    return true;
  }
  const int period = drones_ != nullptr ? drones_->ticks() : 1;
  // Sensors.measure: quantised joint angles, then uniform noise
  Vec9 q_m = q9;
  if (in_.encoder_step > 0.0) {
    const double step = in_.encoder_step;
    const double joint1 = std::nearbyint((q9[PHI1] - q9[PHI]) / step) * step;
    const double joint3 = std::nearbyint(q9[Q21] / step) * step;
    const double joint2 = std::nearbyint((q9[PHI2] - q9[PHI] - q9[Q21]) / step) * step;
    q_m[Q21] = joint3;
    q_m[PHI1] = q9[PHI] + joint1;
    q_m[PHI2] = q9[PHI] + joint3 + joint2;
  }
  if (in_.noise != nullptr) q_m += row<9>(in_.noise, k / period);  // one draw per measurement
  bool fresh[9];
  Vec9 age = Vec9::Zero();
  if (mocap_fresh_ != nullptr) {  // _Loop.measure with a motion capture
    const int64_t m = mocap_fresh_[k];
    for (int c = 0; c < 9; ++c) fresh[c] = c == Q21;
    if (m >= 0) {
      const int64_t taken = mocap_taken_[m];
      Vec9 pose = taken == k ? q9 : Vec9(row<9>(log_.q, static_cast<int>(taken)));
      if (mocap_noise_ != nullptr) pose += row<9>(mocap_noise_, static_cast<int>(mocap_uses_++));
      mocap_value_ = pose;
    }
    for (int c = 0; c < 9; ++c) {
      if (c == Q21) continue;
      q_m[c] = mocap_value_[c];
      fresh[c] = m >= 0;
      if (m >= 0) age[c] = (k - mocap_taken_[m]) * in_.dt;
    }
  }
  row<9>(log_.q_measured, k) = q_m;
  const Vec9 q_seen = row<9>(log_.q_measured, std::max(0, k - in_.delay * period));
  Vec8 reported;
  if (drones_ != nullptr && drones_->reported(reported)) {  // OffboardController.estimate
    predicted_ = cascade_.predict(reported);
    has_predicted_ = true;
  }
  const bool mocap = mocap_fresh_ != nullptr;
  estimator_.update(q_seen, has_predicted_ ? &predicted_ : nullptr, mocap ? fresh : nullptr,
                    mocap ? &age : nullptr);
  if (drones_ != nullptr && fuse_gyros_ && drones_->read() && estimator_.started)
    estimator_.fuse_rates(gyro_rates(estimator_.q, drones_->readings()), rate_gain_,
                          k * in_.dt - drones_->read_at() * in_.dt, bias_gain_);
  const Vec9* b = estimator_.disturbance ? &estimator_.b : nullptr;
  Vec3 F_seen;
  const Vec3* tool_force = nullptr;
  ContactReference contact;
  bool in_force_control = false;
  if (!plant_.walls().empty()) {  // SimulationLoop._contact_tick
    const Vec3 F_true = plant_.contact_force();
    row<3>(log_.contact_force, k) = F_true;
    bool inside = false;
    for (const Wall& wall : plant_.walls()) inside |= wall.penetration(q9.head<3>()) > 0.0;
    log_.in_contact[k] = inside;
    if (in_.force_sensor) {
      F_seen = F_true;
      if (in_.force_noise != nullptr) F_seen += row<3>(in_.force_noise, k);
      tool_force = &F_seen;
    }
    if (task_ != nullptr) {
      if (task_->contact_missed(t)) {
        failure_ = LoopFailure{k, "no_contact", "", task_->phases().found};  // NaN: not found
        return false;
      }
      const Vec3& seen = tool_force != nullptr ? F_seen : tool_force_estimate_;
      const double normal_force = seen.dot(task_->wall().n);
      const PushReference r = task_->reference(t, estimator_.q, normal_force, reference.data());
      desired = r.q;
      rate = r.qd;
      acceleration = r.qdd;
      log_.force_measured[k] = normal_force;
      if (r.has_force) {
        log_.force_desired[k] = r.force;
        contact = ContactReference{task_->n_in(), r.force,          r.touched,
                                   r.touch,       r.approach_speed, r.steady};
        in_force_control = true;
      }
      if (out_of_bounds(k, q9, desired, error)) return false;
    }
  }
  rate_ = rate;
  acceleration_ = acceleration;
  Vec6 rolls;  // a push's exact rolls: those of its reconfiguration (the flip), until the approach
  const bool use_rolls =
      in_.rolls != nullptr && (task_ == nullptr || k * in_.dt < task_->approach_start());
  if (use_rolls) rolls = row<6>(in_.rolls, k);
  Vec5 crossing;
  if (in_.crossing != nullptr) crossing = row<5>(in_.crossing, k);
  cascade_.step(estimator_.q, estimator_.v, desired, rate, acceleration, b,
                in_force_control ? &contact : nullptr, tool_force, out_,
                use_rolls ? &rolls : nullptr,
                in_.crossing != nullptr ? &crossing : nullptr);
  predicted_ = out_.predicted_acceleration;
  has_predicted_ = true;
  desired_ = desired;
  command_ = out_.rotor_forces;
  if (drones_ != nullptr) {
    drones_->send(out_, cascade_.config().mixer);
    command_ = drones_->step(q9, v9);
    drones_->record(k);
  }
  if (task_ != nullptr) {
    if (in_force_control) {
      log_.force_measured[k] = out_.contact_force.dot(task_->wall().n);
    } else if (!in_.force_sensor && b != nullptr) {
      // the contact as the disturbance estimate sees it, for the next tick's search
      tool_force_estimate_ = cascade_.unexplained_tool_force(*b);
    }
  }
  log_row(k, q9, v9, desired, error);
  return true;
}

// SimulationLoop.tick's row, the columns every tick writes (an outer period's or not: between
// two, the estimator and the cascade's output hold, and so do their columns).
void Loop::log_row(int k, const Vec9& q9, const Vec9& v9, const Vec4& desired, double error) {
  log_.t[k] = k * in_.dt;
  row<9>(log_.q, k) = q9;
  row<9>(log_.v, k) = v9;
  row<9>(log_.q_estimated, k) = estimator_.q;
  row<9>(log_.v_estimated, k) = estimator_.v;
  row<4>(log_.q_p_desired, k) = desired;
  row<2>(log_.roll_desired, k) = out_.attitude_desired.tail<2>();
  row<4>(log_.attitude_desired, k) = out_.attitude_desired;
  row<2>(log_.thrusts, k) = out_.thrusts;
  row<6>(log_.torques, k) = out_.torques;
  row<8>(log_.rotor_forces_commanded, k) = command_;
  auto q_p_error = row<4>(log_.q_p_error, k);
  for (int j = 0; j < 4; ++j) q_p_error[j] = q9[Q_P[j]] - desired[j];
  row<2>(log_.drone_rates, k) = Vec2(v9[PHI1], v9[PHI2]);
  log_.loop_residual[k] = plant_.residual;
  if (estimator_.disturbance) row<9>(log_.disturbance_estimated, k) = estimator_.b;
  log_.effector_error[k] = error;
}

bool Loop::advance(int k) {
  Eigen::Matrix3d external;
  const Eigen::Matrix3d* forces = nullptr;
  if (in_.external != nullptr) {
    // rows: tool, drone 1's CoM, drone 2's CoM (C order, as the log's (3, 3))
    external = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(
        in_.external + static_cast<std::ptrdiff_t>(k) * 9);
    forces = &external;
  }
  const auto failure = plant_.step(command_, forces);
  row<8>(log_.rotor_forces, k) = plant_.clipped;
  row<8>(log_.rotor_forces_applied, k) = plant_.applied;
  if (forces != nullptr)
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(log_.external_forces +
                                                            static_cast<std::ptrdiff_t>(k) * 9) =
        external;
  for (int j = 0; j < 8; ++j) log_.saturated[8 * k + j] = plant_.excess[j] != 0.0;
  if (failure) {
    failure_ = LoopFailure{k + 1, failure->reason, failure->message, 0.0};
    return false;
  }
  return true;
}

void Loop::held_tick(int k, const Vec9& q9, const Vec9& v9, Vec4 desired, double error) {
  if (task_ != nullptr) {
    desired = desired_;
    error = tool_error(q9, desired);
  }
  if (!plant_.walls().empty()) {
    row<3>(log_.contact_force, k) = plant_.contact_force();
    bool inside = false;
    for (const Wall& wall : plant_.walls()) inside |= wall.penetration(q9.head<3>()) > 0.0;
    log_.in_contact[k] = inside;
    log_.force_desired[k] = log_.force_desired[k - 1];  // as the offboard saw them
    log_.force_measured[k] = log_.force_measured[k - 1];
  }
  command_ = drones_->step(q9, v9);
  drones_->record(k);
  row<9>(log_.q_measured, k) = row<9>(log_.q_measured, k - 1);
  log_row(k, q9, v9, desired, error);
}

ActionStep Loop::act(int k, int count, const Vec8& action, bool residual, double force_max) {
  ActionStep step;
  step.k = k;
  for (int i = 0; i < count; ++i) {
    if (k >= n_) {
      step.truncated = true;
      break;
    }
    auto command = row<8>(log_.rotor_forces_commanded, k);
    const Vec8 forces = residual ? Vec8(command + action) : action;
    if (forces != command) {  // the policy's, not the cascade's
      command = forces;
      out_.rotor_forces = command_ = forces;
      predicted_ = cascade_.predict(forces);
    }
    const bool advanced = advance(k);
    step.reward += reward(k, force_max);
    if (advanced) tick(step.k = ++k);
    if (failure_.rows >= 0) {
      step.terminated = true;
      break;
    }
    if (task_ != nullptr && task_->finished(k * in_.dt)) {
      step.truncated = true;
      break;
    }
  }
  if (k >= n_ && !step.terminated) step.truncated = true;
  return step;
}

void Loop::finish(int k) {
  n_ = k;
  last_row(k);
}

void Loop::observe(int k, double* out) const {
  Eigen::Map<Vec9>{out} = row<9>(log_.q_estimated, k);
  Eigen::Map<Vec9>{out + 9} = row<9>(log_.v_estimated, k);
  Eigen::Map<Vec4>{out + 18} = row<4>(log_.q_p_desired, k);
  Eigen::Map<Vec4>{out + 22} = rate_;
  Eigen::Map<Vec4>{out + 26} = acceleration_;
  if (task_ != nullptr) {
    out[30] = log_.force_measured[k];
    out[31] = log_.force_desired[k];
  }
}

double Loop::reward(int k, double force_max) const {
  const double error = log_.effector_error[k] / 0.01;
  const double effort = (row<8>(log_.rotor_forces_applied, k) / force_max).squaredNorm();
  int clipped = 0;
  for (int j = 0; j < 8; ++j) clipped += log_.saturated[8 * k + j] ? 1 : 0;
  double reward = -(error * error) - 0.01 * effort - 0.1 * clipped;
  if (task_ != nullptr) {
    const double normal = row<3>(log_.contact_force, k).dot(task_->wall().n);
    const double miss = normal - log_.force_desired[k];
    reward -= miss * miss;
  }
  return reward;
}

void Loop::last_row(int k) {
  const Vec8 clipped = plant_.mixer().clip(row<8>(log_.rotor_forces_commanded, k));
  row<8>(log_.rotor_forces, k) = clipped;
  row<8>(log_.rotor_forces_applied, k) =
      plant_.lag.on && plant_.lag.started ? plant_.lag.forces : clipped;
  if (k > 0)
    row<9>(log_.external_forces, k) = row<9>(log_.external_forces, k - 1);
  else
    row<9>(log_.external_forces, k).setZero();
}

}  // namespace flypar
