// Rotor allocation (paper §3.1): the mixer, its inverse and the rotor limits.
// Mirrors flypar/robot/allocation.py (Mixer); the matrices come from flypar.robot.allocation.mixer_matrix.
#pragma once

#include <algorithm>

#include "robot/model.hpp"

namespace flypar {

struct Mixer {
  Mat4 matrix = Mat4::Identity();   // [f_z, τx, τy, τz] = A [f1, f2, f3, f4]
  Mat4 inverse = Mat4::Identity();
  double low = 0.0, high = 12.0;    // rotor limits (N)

  // Mixer.wrenches: body wrenches (2, 6) [fx fy fz τx τy τz] of the 8 rotor forces.
  Eigen::Matrix<double, 2, 6> wrenches(const Vec8& f) const {
    Eigen::Matrix<double, 2, 6> w = Eigen::Matrix<double, 2, 6>::Zero();
    w.row(0).tail<4>() = (matrix * f.head<4>()).transpose();
    w.row(1).tail<4>() = (matrix * f.tail<4>()).transpose();
    return w;
  }
  // Mixer.rotor_forces: the 8 rotor forces of thrusts f (2) and torques τ (6).
  Vec8 rotor_forces(const Vec2& f, const Vec6& tau) const {
    Vec8 out;
    out.head<4>() = inverse * Vec4(f[0], tau[0], tau[1], tau[2]);
    out.tail<4>() = inverse * Vec4(f[1], tau[3], tau[4], tau[5]);
    return out;
  }
  // Mixer.keep_torques: each drone's four shifted by one amount to fit the limits.
  Vec8 keep_torques(const Vec8& forces) const {
    Vec8 shifted = forces;
    for (int d = 0; d < 2; ++d) {
      auto f = shifted.segment<4>(4 * d);
      const double top = f.maxCoeff(), bottom = f.minCoeff();
      if (top - bottom > high - low) {
        f.array() += 0.5 * (high + low) - 0.5 * (top + bottom);
      } else if (top > high) {
        f.array() -= top - high;
      } else if (bottom < low) {
        f.array() += low - bottom;
      }
    }
    return shifted;
  }
  // Mixer.yaw_gives_way: each drone's yaw moment scaled down until its four fit the limits.
  Vec8 yaw_gives_way(const Vec8& forces) const {
    Vec8 out = forces;
    for (int d = 0; d < 2; ++d) {
      const Vec4 f = out.segment<4>(4 * d);
      if (f.minCoeff() >= low && f.maxCoeff() <= high) continue;  // it fits: unchanged
      const Vec4 yaw = inverse.col(3) * matrix.row(3).dot(f);  // the τz part of the four
      const Vec4 g = f - yaw;
      double scale = 0.0;
      if (g.minCoeff() >= low && g.maxCoeff() <= high) {
        scale = 1.0;
        for (int k = 0; k < 4; ++k) {
          if (yaw[k] > 0.0) scale = std::min(scale, (high - g[k]) / yaw[k]);
          else if (yaw[k] < 0.0) scale = std::min(scale, (low - g[k]) / yaw[k]);
        }
      }
      // on the limit, not a rounding beyond it
      out.segment<4>(4 * d) = scale > 0.0 ? Vec4((g + scale * yaw).cwiseMax(low).cwiseMin(high)) : g;
    }
    return out;
  }
  // Mixer.clip: the forces clipped to the limits.
  Vec8 clip(const Vec8& f) const { return f.cwiseMax(low).cwiseMin(high); }
};

}  // namespace flypar
