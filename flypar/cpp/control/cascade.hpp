// The paper's cascaded feedback-linearisation controller (§4, eq. 19-29), with the
// disturbance cancellation and force/position control of flypar.
// Mirrors flypar/control/cascade.py (CascadeController and its stages).
#pragma once

#include "robot/allocation.hpp"
#include "robot/dynamics.hpp"
#include "control/filters.hpp"

namespace flypar {

// What CascadeController reads of ControllerSettings and the robot, resolved in Python.
struct ControllerConfig {
  double kp_p = 9.0, kd_p = 6.0;  // chain loop (eq. 21)
  double kp_x = 4.0, kd_x = 4.0;  // lateral loop (eq. 20)
  Vec4 kp_a = Vec4::Zero(), kd_a = Vec4::Zero();  // attitude loop (eq. 27)
  double total_mass = 0.0, drone_mass = 0.0;
  Vec2 offsets = Vec2::Zero();  // d_1, d_2 (m), eq. (29)
  bool perturbation_compensation = true;
  bool keep_torques = false;
  bool lateral_disturbance = false;  // b in the lateral loop too
  bool yaw_gives_way = false;        // Mixer.yaw_gives_way on the command
  double dt = 1e-3;
  Eigen::MatrixXd sections;  // the derivative filters' Butterworth sections (n, 5)
  // attitude_feedforward == "reference": the reference's rolls, filtered by these sections
  bool reference_feedforward = false;
  Eigen::MatrixXd reference_sections;
  // attitude_feedforward == "exact": the reference's exact rolls, given to step each tick
  bool exact_feedforward = false;
  Mixer mixer;
  // RotorLagModel (off: the paper's instantaneous rotors)
  bool rotor_lag = false;
  double lag_decay = 0.0, lag_mean_weight = 0.0, lag_lead = 1.0;
  // InteractionSettings
  bool impedance = false;
  double normal_damping = 3.0, admittance = 5e-3, force_gain = 0.0, force_integral = 1.5;
  double integral_limit = 10.0, impedance_stiffness = 100.0, impedance_damping = 40.0;
  double tare_weight = 0.0;  // InteractionSettings.tare_weight(dt); 0: no tare
};

// flypar.control.ContactReference
struct ContactReference {
  Vec3 normal = Vec3::Zero();
  double force_desired = 0.0;
  bool touched = false;
  Vec3 touch = Vec3::Zero();
  double approach_speed = 0.0;
  bool force_steady = true;
};

// flypar.control.ControlOutput
struct ControlOutput {
  Vec8 rotor_forces;
  Vec2 thrusts;
  Vec6 torques;
  Vec4 attitude_desired, attitude_rate_desired, attitude_acceleration_desired;
  Vec4 u_p, u_a, chain_forces;
  Vec2 com;
  Vec9 predicted_acceleration;
  bool has_contact_force = false;
  Vec3 contact_force = Vec3::Zero();
};

// flypar.control.cascade.RotorLagModel: the controller's model of its rotors' lag, whose
// command leads the needed forces (the parameters are ControllerConfig's).
struct RotorLagModel {
  bool started = false, has_next = false;
  Vec8 forces = Vec8::Zero(), next = Vec8::Zero();  // f̂ at this period's start; at its end

  void reset() { started = has_next = false; }
  // RotorLagModel.command: the command that leads `needed`; starts a new period
  Vec8 command(const Vec8& needed, const ControllerConfig& c) {
    if (has_next) {
      forces = next;
      started = true;
    }
    if (!started) {
      forces = c.mixer.clip(needed);
      started = true;
    }
    return forces + c.lag_lead * (needed - forces);
  }
  // RotorLagModel.applied: the mean force over this period under the clipped command
  Vec8 applied(const Vec8& clipped, const ControllerConfig& c) {
    const Vec8 start = started ? forces : clipped;
    next = clipped + (start - clipped) * c.lag_decay;
    has_next = true;
    return clipped + (start - clipped) * c.lag_mean_weight;
  }
};

class Cascade {
 public:
  Cascade(RobotPtr robot, ControllerConfig config);
  // CascadeController.reset
  void reset();
  // CascadeController.step; b, contact, tool_force, rolls (φ1, φ2, their rates and
  // accelerations: flypar.control.rolls.RollProfile.at) and crossing ([λ², f_p^d] of a
  // planned crossing: flypar.control.crossing.crossing_table) may be null.
  void step(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d, const Vec4& qd_p_d,
            const Vec4& qdd_p_d, const Vec9* b, const ContactReference* contact,
            const Vec3* tool_force, ControlOutput& out, const Vec6* rolls = nullptr,
            const Vec5* crossing = nullptr);
  // CascadeController.predict: the model's q̈9 at the last tick under rotor_forces.
  Vec9 predict(const Vec8& rotor_forces);
  const RotorLagModel& rotor_lag() const { return lag_; }
  // CascadeController.unexplained_tool_force: Λ b_tool (N) at the last tick's terms.
  Vec3 unexplained_tool_force(const Vec9& b) const { return unexplained_tool_force(b, terms_); }
  const TickTerms& terms() const { return terms_; }
  TermsEvaluator& evaluator() { return evaluator_; }
  const ControllerConfig& config() const { return config_; }

 private:
  Vec4 chain_feedback(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d, const Vec4& qd_p_d,
                      const Vec4& qdd_p_d) const;
  void chain_forces(const Vec9& q9, const Vec4& u_p, const Vec9* b, const Vec3* F, Vec4& f_u,
                    Vec2& f, Vec2& u_phi) const;
  void interaction(const Vec9& q9, const Vec9& v9, Eigen::Ref<Vec2> u_tool, Vec9* b,
                   const Vec3* F_measured, const ContactReference& contact, Vec3& F_seen,
                   Vec3& F_inv);
  Vec3 unexplained_tool_force(const Vec9& b, const TickTerms& terms) const;
  void low_pass(const Vec9& b);  // CascadeController._low_pass
  double lateral_loop(const Vec9& q9, const Vec2& f, const Vec9* b) const;
  Vec9 prediction(const Vec8& rotor_forces, const Vec3* F);
  // CascadeController.pitch_derivatives: d/dt, d²/dt² of u_θ from the CoM's model
  void pitch_derivatives(const Vec9& q9, const Vec9& v9, const Vec2& f, const Vec9* b,
                         double& rate, double& acceleration) const;
  // CascadeController.reference_attitude
  Vec4 reference_attitude(const Vec9& q9, const Vec9& v9, const Vec4& q_p_d, const Vec4& qd_p_d,
                          const Vec4& qdd_p_d);

  ControllerConfig config_;
  TermsEvaluator evaluator_;
  TickTerms terms_;
  FilteredDerivative<4> attitude_derivative_, reference_derivative_;
  TickTerms reference_terms_;  // M_t, c_t at the desired chain (attitude_feedforward)
  RotorLagModel lag_;
  bool started_ = false;
  const Vec6* rolls_ = nullptr;  // this tick's exact rolls (exact_feedforward), or null
  const Vec5* crossing_ = nullptr;  // this tick's [λ², f_p^d] (λ² > 0), or null
  bool holding_b_ = false;          // b's chain part held through a planned crossing
  Vec4 held_b_ = Vec4::Zero();
  double force_integral_ = 0.0;
  bool in_contact_ = false;
  bool has_slow_b_ = false, has_tare_ = false;
  Vec9 slow_b_ = Vec9::Zero();  // b low-passed over InteractionSettings.tare_time
  Vec3 tare_ = Vec3::Zero();    // the model's normal force error at the tool, held in contact
  bool has_tool_force_ = false;
  Vec3 tool_force_ = Vec3::Zero();
};

}  // namespace flypar
