// The push scenario at run time: the reference of each tick, the wall found, the phases.
// Mirrors flypar/control/interaction.py (PushTask.reference, force_at, _contact_reference,
// finished, contact_missed); the plan's fixed points come from the Python PushTask.
#pragma once

#include <cmath>
#include <limits>

#include "world/contact.hpp"

namespace flypar {

// flypar.control.interaction.CONTACT_FORCE_THRESHOLD, ESTIMATED_FORCE_THRESHOLD, CONTACT_TOLERANCE,
// TOUCH_SPEED, TOUCH_TIME_LIMIT
constexpr double CONTACT_FORCE_THRESHOLD = 0.1;
constexpr double ESTIMATED_FORCE_THRESHOLD = 1.0;
constexpr double CONTACT_TOLERANCE = 1e-2;
constexpr double TOUCH_SPEED = 3e-3;
constexpr double TOUCH_TIME_LIMIT = 2.0 * CONTACT_TOLERANCE / TOUCH_SPEED;

// flypar.control.trajectory.smooth_step: s, s', s'' of the degree-9 rest-to-rest profile.
void smooth_step(double tau, double& s, double& ds, double& dds);

// flypar.control.interaction.PushPlan, as the task reads it.
struct PushPlan {
  double force = 2.0, phi = 0.0, q21 = 0.0, standoff = 0.02, approach_speed = 0.02;
  double approach_limit = 0.05, ramp_time = 1.0, slide = 0.2, slide_time = 4.0;
  double hold_time = 1.0, release_time = 0.5, back_off = 0.05, back_off_time = 1.0;
  double tail = 1.0;
};

// What PushTask.reference returns at one tick.
struct PushReference {
  Vec4 q = Vec4::Zero(), qd = Vec4::Zero(), qdd = Vec4::Zero();
  bool has_force = false;  // force/position control (a desired force)
  double force = 0.0;
  bool touched = false;
  Vec3 touch = Vec3::Zero();
  double approach_speed = 0.0;
  bool steady = false;
};

// The times (s) each phase started; NaN until reached (PushTask.phases).
struct PushPhases {
  static constexpr double NONE = std::numeric_limits<double>::quiet_NaN();
  double found = NONE, press = NONE, slide = NONE, hold = NONE, back_off = NONE;
  double withdraw = NONE, end = NONE;
};

class PushTask {
 public:
  PushTask(const PushPlan& plan, const Wall& wall, const Vec3& n_in, const Vec3& tangent,
           const Vec4& pre_contact, double approach_start, bool force_sensor);
  // PushTask.reference at t; `reconfigure` the reconfiguration's (q, q̇, q̈) row at t (12).
  PushReference reference(double t, const Vec9& q_estimated, double normal_force,
                          const double* reconfigure);
  bool finished(double t) const;        // PushTask.finished
  bool contact_missed(double t) const;  // PushTask.contact_missed
  const PushPhases& phases() const { return phases_; }
  const Wall& wall() const { return wall_; }
  const Vec3& n_in() const { return n_in_; }
  bool touched() const { return touched_; }
  double approach_start() const { return approach_start_; }
  const Vec3& touch() const { return touch_; }

 private:
  double force_at(double t, double t_contact) const;
  void contact_reference(double t, double t_contact, Vec4& q, Vec4& qd, Vec4& qdd) const;

  PushPlan plan_;
  Wall wall_;
  Vec3 n_in_, tangent_;
  Vec4 pre_contact_, anchor_ = Vec4::Zero(), back_off_from_ = Vec4::Zero();
  double approach_start_;
  bool force_sensor_;
  bool found_ = false, touched_ = false, backing_off_ = false;
  Vec3 touch_ = Vec3::Zero();
  double t_contact_ = 0.0;
  PushPhases phases_;
};

}  // namespace flypar
