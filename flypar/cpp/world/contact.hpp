// Walls the tool touches: a pad that never pulls, with regularised Coulomb friction.
// Mirrors flypar/world/contact.py (Wall.penetration, Wall.force, contact_force).
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include "robot/model.hpp"

namespace flypar {

// flypar.world.contact.FRICTION_VELOCITY (m/s)
constexpr double FRICTION_VELOCITY = 5e-3;

struct Wall {
  Vec3 point = Vec3::Zero();
  Vec3 n = Vec3::UnitY();  // unit normal out of the face
  double stiffness = 1000.0, damping = 10.0, friction = 0.3;
  double top = std::numeric_limits<double>::infinity();  // no top: +inf

  // Wall.penetration: δ (m) behind the face, −inf above the top.
  double penetration(const Vec3& p) const {
    if (p[2] >= top) return -std::numeric_limits<double>::infinity();
    return (point - p).dot(n);
  }
  // Wall.force: the force (N, world) on a tool at p moving at v.
  Vec3 force(const Vec3& p, const Vec3& v) const {
    const double delta = penetration(p);
    if (!(delta > 0.0)) return Vec3::Zero();
    const double normal_speed = v.dot(n);
    const double f_n = stiffness * delta - damping * normal_speed;  // k δ + c δ̇
    if (f_n <= 0.0) return Vec3::Zero();
    const Vec3 v_t = v - normal_speed * n;
    const double speed = std::sqrt(v_t.dot(v_t));
    return f_n * n - (friction * f_n / std::max(speed, FRICTION_VELOCITY)) * v_t;
  }
};
using Walls = std::vector<Wall>;

// flypar.world.contact.contact_force: the sum of the walls' forces.
inline Vec3 contact_force(const Walls& walls, const Vec3& p, const Vec3& v) {
  Vec3 total = Vec3::Zero();
  for (const Wall& wall : walls) total += wall.force(p, v);
  return total;
}

}  // namespace flypar
