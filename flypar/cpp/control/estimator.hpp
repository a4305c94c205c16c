// State estimation from the measured q9: nine steady-state Kalman filters with the
// model's prediction, and the disturbance estimate b (paper §5.1).
// Mirrors flypar/control/estimator.py (StateEstimator.update); the gains come from
// flypar.control.estimator.steady_state_gain(_with_disturbance), computed once in Python.
#pragma once

#include <cmath>

#include "robot/model.hpp"

namespace flypar {

class Estimator {
 public:
  Estimator() = default;
  Estimator(const Vec9& position_gain, const Vec9& velocity_gain, const Vec9& disturbance_gain,
            bool disturbance, double dt)
      : position_gain(position_gain),
        velocity_gain(velocity_gain),
        disturbance_gain(disturbance_gain),
        disturbance(disturbance),
        dt(dt) {}

  void reset(const Vec9& q9, const Vec9& v9) {
    q = q9;
    v = v9;
    b.setZero();
    rate_bias.setZero();
    started = true;
  }
  // StateEstimator.update: fuse one measurement; `acceleration` the model's q̈9 (or null);
  // `fresh` (or null: all) the coordinates it carries anew, `age` (or null: 0) how old (s).
  void update(const Vec9& measured, const Vec9* acceleration, const bool* fresh = nullptr,
              const Vec9* age = nullptr) {
    if (!started) {
      reset(measured, Vec9::Zero());
      return;
    }
    Vec9 a = acceleration == nullptr ? Vec9::Zero() : *acceleration;
    if (disturbance) a += b;
    last_acceleration = a;
    const Vec9 q_prior = q + dt * v + 0.5 * dt * dt * a;
    const Vec9 v_prior = v + dt * a;
    Vec9 innovation;
    if (age == nullptr) {
      innovation = measured - q_prior;
    } else {  // the prior as it was when the measurement was taken
      const Vec9 back = q_prior - age->cwiseProduct(v_prior) +
                        (0.5 * *age).cwiseProduct(*age).cwiseProduct(a);
      innovation = measured - back;
    }
    if (fresh != nullptr)
      for (int k = 0; k < 9; ++k)
        if (!fresh[k]) innovation[k] = 0.0;
    q = q_prior + position_gain.cwiseProduct(innovation);
    v = v_prior + velocity_gain.cwiseProduct(innovation);
    if (disturbance) b += disturbance_gain.cwiseProduct(innovation);
  }

  // StateEstimator.fuse_rates: the estimated rates corrected towards measured ones (NaN: none).
  // `age` (s): how old the rates are, compared with the estimate then, q̇ − age q̈.
  // The measured rates are taken less their estimated bias, which follows the innovation.
  void fuse_rates(const Vec9& rates, const Vec9& gain, double age = 0.0, double bias_gain = 0.0) {
    const Vec9 then = v - age * last_acceleration;
    for (int k = 0; k < 9; ++k) {
      if (!std::isfinite(rates[k])) continue;
      const double innovation = rates[k] - rate_bias[k] - then[k];
      v[k] = v[k] + gain[k] * innovation;
      rate_bias[k] = rate_bias[k] + bias_gain * innovation;
    }
  }

  Vec9 position_gain = Vec9::Zero(), velocity_gain = Vec9::Zero();
  Vec9 disturbance_gain = Vec9::Zero();
  bool disturbance = true;
  double dt = 1e-3;
  Vec9 q = Vec9::Zero(), v = Vec9::Zero(), b = Vec9::Zero();
  Vec9 last_acceleration = Vec9::Zero();
  Vec9 rate_bias = Vec9::Zero();  // StateEstimator.rate_bias  // what the last update predicted with (model's + b)
  bool started = false;
};

}  // namespace flypar
