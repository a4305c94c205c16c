// Mirrors flypar/control/cascade.py: CascadeController.step and its stages, one function each.
#include "control/cascade.hpp"

#include <cmath>

namespace flypar {

Cascade::Cascade(RobotPtr robot, ControllerConfig config)
    : config_(std::move(config)),
      evaluator_(std::move(robot)),
      attitude_derivative_(config_.sections, config_.dt),
      reference_derivative_(
          config_.reference_feedforward ? config_.reference_sections : config_.sections,
          config_.dt) {}

void Cascade::reset() {
  started_ = false;
  force_integral_ = 0.0;
  in_contact_ = false;
  holding_b_ = false;
  has_slow_b_ = has_tare_ = false;
  lag_.reset();
}

void Cascade::step(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d, const Vec4& qd_p_d,
                   const Vec4& qdd_p_d, const Vec9* b_in, const ContactReference* contact,
                   const Vec3* tool_force, ControlOutput& out, const Vec6* rolls,
                   const Vec5* crossing) {
  evaluator_.tick_terms(q9, v9, terms_);  // Pinocchio, at the measured state
  rolls_ = config_.exact_feedforward ? rolls : nullptr;
  crossing_ = crossing != nullptr && (*crossing)[0] > 0.0 ? crossing : nullptr;
  Vec9 b_store = b_in == nullptr ? Vec9::Zero() : *b_in;
  Vec9* b = b_in == nullptr ? nullptr : &b_store;
  if (b_in != nullptr) low_pass(*b_in);
  if (crossing_ == nullptr) {
    holding_b_ = false;
  } else if (b != nullptr) {  // through the crossing the chain loop cancels b as it entered it
    if (!holding_b_) {
      for (int k = 0; k < 4; ++k) held_b_[k] = b_store[Q_P[k]];
      holding_b_ = true;
    }
    for (int k = 0; k < 4; ++k) b_store[Q_P[k]] = held_b_[k];
  }
  const Vec3* F_inv = tool_force;
  Vec3 F_inv_store;
  Vec2 f, u_phi;
  out.has_contact_force = false;
  out.contact_force.setZero();
  out.u_p = chain_feedback(q9, v9, q_p_d, qd_p_d, qdd_p_d);  // eq. (21)
  if (contact == nullptr) {
    in_contact_ = false;
    has_tare_ = false;
  } else {  // force/position control: the normal part of u_p and of the tool's force replaced
    interaction(q9, v9, out.u_p.head<2>(), b, tool_force, *contact, out.contact_force,
                F_inv_store);
    out.has_contact_force = true;
    F_inv = &F_inv_store;
  }
  chain_forces(q9, out.u_p, b, F_inv, out.chain_forces, f, u_phi);
  const double u_theta = lateral_loop(q9, f, config_.lateral_disturbance ? b : nullptr);
  const Vec4 q_a_d(0.0, u_theta, u_phi[0], u_phi[1]);
  // the attitude filters (§5.1), of q_a^d or of the reference's attitude
  FilteredDerivative<4>& derivative =
      config_.reference_feedforward ? reference_derivative_ : attitude_derivative_;
  const Vec4 signal = config_.reference_feedforward
                          ? reference_attitude(q9, v9, q_p_d, qd_p_d, qdd_p_d)
                          : q_a_d;
  if (!started_) {
    derivative.reset(signal);
    started_ = true;
  }
  Vec4 qd_a_d, qdd_a_d;
  derivative(signal, qd_a_d, qdd_a_d);
  if (rolls_ != nullptr) {  // the rolls': the exact rolls' rates and accelerations
    qd_a_d.tail<2>() = rolls_->segment<2>(2);
    qdd_a_d.tail<2>() = rolls_->tail<2>();
  }
  if (config_.reference_feedforward)  // the pitch's, from the lateral loop's model
    pitch_derivatives(q9, v9, f, config_.lateral_disturbance ? b : nullptr, qd_a_d[1],
                      qdd_a_d[1]);
  // the attitude loop, eq. (27), (29), (28)
  Vec4 e_a, ed_a, asked;
  for (int k = 0; k < 4; ++k) {
    e_a[k] = q9[Q_A[k]] - q_a_d[k];
    ed_a[k] = v9[Q_A[k]] - qd_a_d[k];
  }
  const Vec4 u_a = qdd_a_d - config_.kp_a.cwiseProduct(e_a) - config_.kd_a.cwiseProduct(ed_a);
  asked = u_a;
  if (b != nullptr)
    for (int k = 0; k < 4; ++k) asked[k] -= (*b)[Q_A[k]];  // the model's share of u_a
  if (config_.perturbation_compensation)  // eq. (29), the rolls the model is asked for
    f += config_.drone_mass * config_.offsets.cwiseProduct(asked.tail<2>());
  Vec9 generalized = terms_.c - terms_.J_f.transpose() * f;
  if (F_inv != nullptr) generalized.head<3>() -= *F_inv;
  const Vec4 rhs = asked + terms_.M_inv_a * generalized;
  const Vec6 tau = terms_.A_tau_pinv * rhs;  // eq. (28), minimum-norm
  // allocation, and the model's prediction for the state estimator
  Vec8 rotor = config_.mixer.rotor_forces(f, tau);
  if (config_.rotor_lag) rotor = lag_.command(rotor, config_);  // lead the lag
  if (config_.yaw_gives_way) rotor = config_.mixer.yaw_gives_way(rotor);
  if (config_.keep_torques) rotor = config_.mixer.keep_torques(rotor);
  has_tool_force_ = tool_force != nullptr;
  if (has_tool_force_) tool_force_ = *tool_force;
  out.rotor_forces = rotor;
  out.thrusts = f;
  out.torques = tau;
  out.attitude_desired = q_a_d;
  out.attitude_rate_desired = qd_a_d;
  out.attitude_acceleration_desired = qdd_a_d;
  out.u_a = u_a;
  out.com = Vec2(terms_.x_G, terms_.vx_G);
  out.predicted_acceleration = prediction(rotor, tool_force);
}

Vec4 Cascade::chain_feedback(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d,
                             const Vec4& qd_p_d, const Vec4& qdd_p_d) const {
  Vec4 e_p, ed_p;
  for (int k = 0; k < 4; ++k) {
    e_p[k] = q9[Q_P[k]] - q_p_d[k];
    ed_p[k] = v9[Q_P[k]] - qd_p_d[k];
  }
  return qdd_p_d - config_.kp_p * e_p - config_.kd_p * ed_p;  // eq. (21)
}

void Cascade::chain_forces(const Vec9& q9, const Vec4& u_p, const Vec9* b, const Vec3* F,
                           Vec4& f_u, Vec2& f, Vec2& u_phi) const {
  Vec4 asked = u_p;  // the model's share of u_p
  if (b != nullptr)
    for (int k = 0; k < 4; ++k) asked[k] -= (*b)[Q_P[k]];
  if (crossing_ != nullptr) {  // near a planned crossing: eq. (7) damped (crossing.py)
    const Mat4& J_p = terms_.J_p;
    Vec4 r = terms_.M_p * asked + terms_.c_p;  // eq. (6)'s right-hand side
    if (F != nullptr) r -= Vec4((*F)[1], (*F)[2], 0.0, 0.0);
    const Vec4 f_plan = crossing_->tail<4>();
    const Mat4 normal = J_p * J_p.transpose() + (*crossing_)[0] * Mat4::Identity();
    const Vec4 f_p = f_plan + normal.llt().solve(J_p * (r - J_p.transpose() * f_plan));
    f_u = f_p + config_.drone_mass * (J_p * asked + terms_.drift);  // eq. (11)
  } else {
    f_u = terms_.M_t * asked + terms_.c_t;  // eq. (22), lower line
    if (F != nullptr)  // eq. (7) with the tool's force: f_p = J_p⁻ᵀ (M_p q̈_p + c_p − Q_F)
      f_u -= terms_.J_pT_lu.solve(Vec4((*F)[1], (*F)[2], 0.0, 0.0));
  }
  for (int i = 0; i < 2; ++i) {
    const double roll = q9[PHI1 + i];
    const double fy = f_u[2 * i], fz = f_u[2 * i + 1];
    f[i] = -std::sin(roll) * fy + std::cos(roll) * fz;  // eq. (22)
    u_phi[i] = std::atan2(-fy, fz);                       // eq. (25), corrected
    if (rolls_ != nullptr) {  // the roll condition |f_u| sin(φ − α) = m_d d φ̇²
      const double rate = (*rolls_)[2 + i];
      double ratio = config_.drone_mass * config_.offsets[i] * (rate * rate);
      ratio /= std::hypot(fy, fz);
      u_phi[i] += std::asin(std::min(1.0, std::max(-1.0, ratio)));
    }
  }
}

void Cascade::interaction(const Vec9& q9, const Vec9& v9, Eigen::Ref<Vec2> u_tool, Vec9* b,
                          const Vec3* F_measured, const ContactReference& contact,
                          Vec3& F_seen, Vec3& F_inv) {
  const ControllerConfig& s = config_;
  const Vec3& n = contact.normal;
  const Vec2 n_yz = n.tail<2>();
  // the normal part of the tool's unexplained force, Λ b_tool
  Vec3 unexplained = b == nullptr ? Vec3::Zero() : unexplained_tool_force(*b, terms_);
  unexplained = unexplained.dot(n) * n;
  // the model's own error along n (the tare): b low-passed, followed while the tool flies
  // free and held from the touch on; the rest is what the wall adds
  if (!contact.touched || !has_tare_) {
    const Vec3 tare = has_slow_b_ ? unexplained_tool_force(slow_b_, terms_) : Vec3::Zero();
    tare_ = tare.dot(n) * n;
    has_tare_ = true;
  }
  unexplained -= tare_;
  F_seen = F_measured == nullptr ? unexplained : *F_measured;
  if (b != nullptr) {  // b's normal part beyond the tare: regulated by the force loop
    Vec9 E_F = Vec9::Zero();
    E_F.head<3>() = unexplained;
    *b -= terms_.M_llt.solve(E_F);
  }
  const double speed = v9.segment<2>(1).dot(n_yz);  // of the tool towards the wall (m/s)
  const Vec2 along = u_tool - u_tool.dot(n_yz) * n_yz;
  const double error = contact.force_desired + F_seen.dot(n);  // F_d − the normal force
  double u_normal =
      -s.normal_damping * (speed - contact.approach_speed - s.admittance * error);
  double push = 0.0;
  if (!contact.touched) {  // before the touch: move in, push nothing
    in_contact_ = false;
  } else if (!s.impedance) {
    if (!in_contact_) {  // the touch: start the integral afresh
      in_contact_ = true;
      force_integral_ = 0.0;
    }
    if (contact.force_steady) {  // while F_d ramps the force lags it: no windup
      const double integral = force_integral_ + s.force_integral * error * s.dt;
      force_integral_ = std::min(s.integral_limit, std::max(-s.integral_limit, integral));
    }
    push = contact.force_desired + s.force_gain * error + force_integral_;
  } else {  // impedance about a set point F_d / K behind the touch
    in_contact_ = true;
    const double depth = (q9.head<3>() - contact.touch).dot(n);
    push = contact.force_desired - s.impedance_stiffness * depth;
    push -= s.impedance_damping * speed;
    u_normal = 0.0;
  }
  F_inv = F_seen - F_seen.dot(n) * n - push * n;
  u_tool = along + u_normal * n_yz;
}

void Cascade::low_pass(const Vec9& b) {
  if (config_.tare_weight == 0.0) {
    has_slow_b_ = false;
  } else if (!has_slow_b_) {
    slow_b_ = b;
    has_slow_b_ = true;
  } else {
    slow_b_ += config_.tare_weight * (b - slow_b_);
  }
}

Vec3 Cascade::unexplained_tool_force(const Vec9& b, const TickTerms& terms) const {
  const Eigen::Matrix<double, 9, 3> E_tool = Eigen::Matrix<double, 9, 3>::Identity();
  const Eigen::Matrix3d M_inv_tool = terms.M_llt.solve(E_tool).topRows<3>();
  return M_inv_tool.partialPivLu().solve(b.head<3>());
}

double Cascade::lateral_loop(const Vec9& q9, const Vec2& f, const Vec9* b) const {
  // eq. (19)-(20), corrected (m_t multiplies); with b, less the CoM's unexplained x
  // acceleration, the CoM aimed where the tool stays at x = 0 (CascadeController.lateral_loop)
  const double vertical = std::cos(q9[PHI1]) * f[0] + std::cos(q9[PHI2]) * f[1];
  double x_G = terms_.x_G, b_x = 0.0;
  if (b != nullptr) {
    b_x = terms_.M_x.dot(*b) / config_.total_mass;
    x_G -= terms_.h_G * std::sin(-config_.total_mass * b_x / vertical);
  }
  const double u_x = -config_.kp_x * x_G - config_.kd_x * terms_.vx_G - b_x;  // eq. (19)
  return config_.total_mass * u_x / vertical;
}

Vec9 Cascade::prediction(const Vec8& rotor_forces, const Vec3* F) {
  Vec8 applied = config_.mixer.clip(rotor_forces);
  if (config_.rotor_lag) applied = lag_.applied(applied, config_);  // the lagging rotors' mean
  const Eigen::Matrix<double, 2, 6> w = config_.mixer.wrenches(config_.mixer.clip(applied));
  Vec6 torques;
  torques << w.row(0).tail<3>().transpose(), w.row(1).tail<3>().transpose();
  Vec9 generalized = terms_.J_f.transpose() * Vec2(w(0, 2), w(1, 2)) +
                     terms_.J_tau.transpose() * torques;
  if (F != nullptr) generalized.head<3>() += *F;
  return terms_.M_llt.solve(generalized - terms_.c);  // eq. (15)
}

void Cascade::pitch_derivatives(const Vec9& q9, const Vec9& v9, const Vec2& f, const Vec9* b,
                                double& rate, double& acceleration) const {
  const double vertical = std::cos(q9[PHI1]) * f[0] + std::cos(q9[PHI2]) * f[1];
  const double m = config_.total_mass;
  const double b_x = b == nullptr ? 0.0 : terms_.M_x.dot(*b) / m;
  const double a_G = vertical * std::sin(q9[THETA]) / m + b_x;
  const double j_G = vertical * std::cos(q9[THETA]) * v9[THETA] / m;
  const double du_x = -config_.kp_x * terms_.vx_G - config_.kd_x * a_G;  // d/dt of eq. (19)
  const double ddu_x = -config_.kp_x * a_G - config_.kd_x * j_G;
  rate = m * du_x / vertical;
  acceleration = m * ddu_x / vertical;
}

Vec4 Cascade::reference_attitude(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d,
                                 const Vec4& qd_p_d, const Vec4& qdd_p_d) {
  Vec9 q = q9, v = v9;
  for (int k = 0; k < 4; ++k) {
    q[Q_P[k]] = q_p_d[k];
    v[Q_P[k]] = qd_p_d[k];
  }
  evaluator_.chain_terms(q, v, reference_terms_);
  const Vec4 f_u = reference_terms_.M_t * qdd_p_d + reference_terms_.c_t;  // eq. (22)
  // eq. (25), corrected; rows of f_u: each drone's y and z force
  return Vec4(0.0, 0.0, std::atan2(-f_u[0], f_u[1]), std::atan2(-f_u[2], f_u[3]));
}

Vec9 Cascade::predict(const Vec8& rotor_forces) {
  return prediction(rotor_forces, has_tool_force_ ? &tool_force_ : nullptr);
}

}  // namespace flypar
