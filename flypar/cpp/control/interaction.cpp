// Mirrors flypar/control/interaction.py: PushTask.reference and the functions it calls.
#include "control/interaction.hpp"

#include <algorithm>

namespace flypar {

void smooth_step(double tau, double& s, double& ds, double& dds) {
  const double t = std::min(std::max(tau, 0.0), 1.0);
  s = std::pow(t, 5) * (126.0 + t * (-420.0 + t * (540.0 + t * (-315.0 + 70.0 * t))));
  ds = std::pow(t, 4) * (630.0 + t * (-2520.0 + t * (3780.0 + t * (-2520.0 + 630.0 * t))));
  dds = std::pow(t, 3) * (2520.0 + t * (-12600.0 + t * (22680.0 + t * (-17640.0 + 5040.0 * t))));
}

PushTask::PushTask(const PushPlan& plan, const Wall& wall, const Vec3& n_in,
                   const Vec3& tangent, const Vec4& pre_contact, double approach_start,
                   bool force_sensor)
    : plan_(plan),
      wall_(wall),
      n_in_(n_in),
      tangent_(tangent),
      pre_contact_(pre_contact),
      approach_start_(approach_start),
      force_sensor_(force_sensor) {}

double PushTask::force_at(double t, double t_contact) const {
  const double tau = std::min(std::max((t - t_contact) / plan_.ramp_time, 0.0), 1.0);
  return plan_.force * (1.0 - std::pow(1.0 - tau, 3));  // F (1 − (1 − τ)³)
}

void PushTask::contact_reference(double t, double t_contact, Vec4& q, Vec4& qd,
                                 Vec4& qdd) const {
  const double slide_start = t_contact + plan_.ramp_time;
  double s, ds, dds;
  smooth_step((t - slide_start) / plan_.slide_time, s, ds, dds);
  q = anchor_;
  qd.setZero();
  qdd.setZero();
  q.head<2>() += plan_.slide * s * tangent_.tail<2>();
  if (slide_start < t && t < slide_start + plan_.slide_time) {
    qd.head<2>() = plan_.slide * ds / plan_.slide_time * tangent_.tail<2>();
    qdd.head<2>() =
        plan_.slide * dds / (plan_.slide_time * plan_.slide_time) * tangent_.tail<2>();
  }
}

PushReference PushTask::reference(double t, const Vec9& q_estimated, double normal_force,
                                  const double* reconfigure) {
  const PushPlan& p = plan_;
  PushReference r;
  if (t < approach_start_) {  // the reconfiguration (a Trajectory, evaluated in Python)
    const Eigen::Map<const Eigen::Matrix<double, 12, 1>> row(reconfigure);
    r.q = row.head<4>();
    r.qd = row.segment<4>(4);
    r.qdd = row.tail<4>();
    return r;
  }
  const Vec3 tool = q_estimated.head<3>();
  const double threshold = force_sensor_ ? CONTACT_FORCE_THRESHOLD : ESTIMATED_FORCE_THRESHOLD;
  bool pressing = normal_force > threshold;
  if (!force_sensor_) pressing = pressing || wall_.penetration(tool) >= 0.0;
  if (!found_) {  // approaching
    const bool near = wall_.penetration(tool) > -CONTACT_TOLERANCE;
    if (!(pressing || near)) {
      r.q = pre_contact_;
      r.q.head<2>() += p.approach_speed * (t - approach_start_) * n_in_.tail<2>();
      r.qd.head<2>() = p.approach_speed * n_in_.tail<2>();
      return r;
    }
    const Vec3 on_face = tool + wall_.penetration(tool) * wall_.n;  // the face point nearest
    anchor_ = Vec4(on_face[1], on_face[2], p.phi, p.q21);
    found_ = true;
    phases_.found = t;
  }
  if (!touched_) {
    if (!pressing) {  // found, not touched yet: move in
      r.q = anchor_;
      r.has_force = true;
      r.force = 0.0;
      r.approach_speed = TOUCH_SPEED;
      return r;
    }
    touched_ = true;
    touch_ = Vec3(0.0, tool[1], tool[2]);
    t_contact_ = t;
    phases_.press = t;
    phases_.slide = t + p.ramp_time;
    phases_.hold = t + p.ramp_time + p.slide_time;
    phases_.back_off = t + p.ramp_time + p.slide_time + p.hold_time;
    phases_.withdraw = t + p.ramp_time + p.slide_time + p.hold_time + p.release_time;
    phases_.end =
        t + p.ramp_time + p.slide_time + p.hold_time + p.release_time + p.back_off_time;
  }
  if (t < phases_.withdraw) {
    contact_reference(t, t_contact_, r.q, r.qd, r.qdd);
    double s, ds, dds;
    smooth_step((t - t_contact_) / p.ramp_time, s, ds, dds);
    const double fading = 1.0 - s;
    double force = force_at(t, t_contact_);
    if (t >= phases_.back_off) {  // the release
      smooth_step((t - phases_.back_off) / p.release_time, s, ds, dds);
      force *= 1.0 - s;
    }
    r.has_force = true;
    r.force = force;
    r.touched = true;
    r.touch = touch_;
    r.approach_speed = TOUCH_SPEED * fading;
    r.steady = phases_.slide <= t && t < phases_.back_off;
    return r;
  }
  if (!backing_off_) {
    Vec4 qd, qdd;
    contact_reference(t, t_contact_, back_off_from_, qd, qdd);
    back_off_from_.head<2>() = q_estimated.segment<2>(1);  // from where the tool is
    backing_off_ = true;
  }
  const double tau = (t - phases_.withdraw) / p.back_off_time;
  double s, ds, dds;
  smooth_step(tau, s, ds, dds);
  const Vec2 direction = -n_in_.tail<2>() * p.back_off;
  r.q = back_off_from_;
  r.q.head<2>() += s * direction;
  if (0.0 < tau && tau < 1.0) {
    r.qd.head<2>() = ds / p.back_off_time * direction;
    r.qdd.head<2>() = dds / (p.back_off_time * p.back_off_time) * direction;
  }
  return r;
}

bool PushTask::finished(double t) const {
  return !std::isnan(phases_.end) && t >= phases_.end + plan_.tail - 1e-9;
}

bool PushTask::contact_missed(double t) const {
  if (touched_ || t < approach_start_) return false;
  if (found_) return t - phases_.found > TOUCH_TIME_LIMIT;
  const double travelled = plan_.approach_speed * (t - approach_start_);
  return travelled > plan_.standoff + plan_.approach_limit;
}

}  // namespace flypar
