// The closed loop of paper §5 at 1 kHz for the built-in scenarios (stabilise, square, any
// Trajectory, with disturbances and walls, and the push with its task): sensors,
// estimator, cascade and plant, filling the log's arrays in place.
// Mirrors flypar/sim/loop.py (SimulationLoop.step: tick, then advance or last_row) and
// flypar/envs/episode.py (PythonEpisode: a policy's action held over several periods).
#pragma once

#include <string>

#include "control/cascade.hpp"
#include "control/estimator.hpp"
#include "control/interaction.hpp"
#include "control/offboard.hpp"
#include "world/plant.hpp"

namespace flypar {

// The log's columns (flypar.sim.LOG_COLUMNS), each a C-contiguous array of rows.
struct LogColumns {
  double *t, *q, *v, *q_measured, *q_estimated, *v_estimated, *q_p_desired, *roll_desired;
  double *attitude_desired, *thrusts, *torques, *rotor_forces_commanded, *rotor_forces;
  double *rotor_forces_applied, *external_forces, *disturbance_estimated, *contact_force;
  double *effector_error, *q_p_error, *drone_rates, *loop_residual;
  double *force_desired, *force_measured;
  bool *saturated, *in_contact;
};

// What the loop reads each tick, drawn or evaluated beforehand in Python.
struct LoopInputs {
  const double* reference = nullptr;    // (n+1, 12): q_p^d, q̇_p^d, q̈_p^d (the push: until
                                        // the approach, its reconfiguration)
  const double* noise = nullptr;        // (n+1, 9) uniform measurement noise, or null
  double encoder_step = 0.0;            // rad per count, 0: no quantisation
  const double* external = nullptr;     // (n, 3, 3) world forces, or null
  const double* force_noise = nullptr;  // (n+1, 3) force-sensor noise, or null
  const double* rolls = nullptr;        // (n+1, 6) the reference's exact rolls, or null
  const double* crossing = nullptr;     // (n+1, 5) [λ², f_p^d] of a planned crossing, or null
  bool force_sensor = true;
  int delay = 0;                        // ticks of measurement delay
  double dt = 1e-3;
  double divergence_bound = 0.5;        // m
  double singularity_threshold = 0.05;  // |sin q21|
};

// Why a run stopped early (flypar.sim's failure tuple, its message formatted in Python).
struct LoopFailure {
  int rows = -1;       // log rows kept; -1: no failure
  std::string reason;  // tracking_error, singularity, nan, loop_residual, no_contact
  std::string message;  // the plant's message (nan, loop_residual)
  double value = 0.0;   // the effector error (m) or q21 (rad)
};

// What an action held over several control periods gave (flypar/envs/episode.py: PythonEpisode.act).
struct ActionStep {
  int k = 0;                // the last tick ticked: the observation's
  double reward = 0.0;      // summed over the periods run
  bool terminated = false;  // the run failed (failure() says why)
  bool truncated = false;   // the run's end
};

class Loop {
 public:
  // `task`: the push's (or null); it must outlive the loop.
  Loop(Cascade& cascade, Estimator& estimator, Plant& plant, const LoopInputs& inputs,
       const LogColumns& log, int n, PushTask* task);
  // Runs ticks [begin, end) (each: measure, estimate, control, log, advance the plant);
  // returns the first tick not run (end, or the tick after a failure).
  int run(int begin, int end);
  // PythonEpisode.start: tick 0 alone (measure, estimate, control, log); false on a failure.
  bool start() { return tick(0); }
  // PythonEpisode.act: from tick k (ticked), for up to `count` periods: the action replaces
  // the cascade's command of the tick (`residual`: is added to it), the plant advances,
  // the next period is ticked. `force_max` (N) scales the reward's effort term.
  ActionStep act(int k, int count, const Vec8& action, bool residual, double force_max);
  // Ends the run at tick k (ticked): its last row, as SimulationLoop.last_row.
  void finish(int k);
  // PythonEpisode.observation of the last tick ticked, k: 30 values (32 for the push).
  void observe(int k, double* out) const;
  // PythonEpisode.reward of period k (its row of the log complete).
  double reward(int k, double force_max) const;
  const LoopFailure& failure() const { return failure_; }
  // The autopilot mode (flypar/control/offboard.py): the estimator and the cascade every
  // drones->ticks() periods, the drones' autopilots every period. `drones` must outlive
  // the loop; null: the direct mode.
  // `rate_gain` (or null: none): the gyros' rates fused into the estimate (Offboard.fuse_gyros).
  void set_drones(Drones* drones, const Vec9* rate_gain = nullptr, double bias_gain = 0.0) {
    drones_ = drones;
    fuse_gyros_ = rate_gain != nullptr;
    if (fuse_gyros_) rate_gain_ = *rate_gain;
    bias_gain_ = bias_gain;
  }
  // A motion capture (flypar.world.sensors.mocap_schedule): the tick each sample is taken at,
  // the newest sample received at each tick (or -1), one noise row (9) per sample used (or
  // null); they must outlive the loop.
  void set_mocap(const int64_t* taken, const int64_t* fresh, const double* noise) {
    mocap_taken_ = taken;
    mocap_fresh_ = fresh;
    mocap_noise_ = noise;
  }
  // The reference's exact rolls (n+1, 6) (flypar.control.rolls.roll_table), for the
  // cascade's exact feedforward; it must outlive the loop.
  void set_rolls(const double* rolls) { in_.rolls = rolls; }
  // [λ², f_p^d] at every tick (n+1, 5) of a plan through the Type-2 singularity
  // (flypar.control.crossing.crossing_table); it must outlive the loop.
  void set_crossing(const double* crossing) { in_.crossing = crossing; }
  int last_tick() const { return n_; }  // the run's last tick (the push ends it early)

 private:
  bool tick(int k);      // SimulationLoop.tick; false on a failure
  // _out_of_bounds: a failure (and true) past the divergence bounds; `error` the tool's (m)
  bool out_of_bounds(int k, const Vec9& q9, const Vec4& desired, double& error);
  bool advance(int k);   // SimulationLoop.advance; false on a failure
  void last_row(int k);  // SimulationLoop.last_row
  // SimulationLoop.tick between two outer periods: the offboard outputs held, the drones fly
  void held_tick(int k, const Vec9& q9, const Vec9& v9, Vec4 desired, double error);
  // the row's columns every tick writes, at the estimator's and the cascade's last state
  void log_row(int k, const Vec9& q9, const Vec9& v9, const Vec4& desired, double error);

  Cascade& cascade_;
  Estimator& estimator_;
  Plant& plant_;
  LoopInputs in_;
  LogColumns log_;
  int n_;
  PushTask* task_;
  Vec3 tool_force_estimate_ = Vec3::Zero();  // Λ b_tool of the last tick (no force sensor)
  Vec9 predicted_ = Vec9::Zero();
  bool has_predicted_ = false;
  ControlOutput out_;
  Vec8 command_ = Vec8::Zero();  // what the plant is given: the cascade's, or the autopilots'
  Drones* drones_ = nullptr;
  Vec4 desired_ = Vec4::Zero();  // the last outer period's q_p^d (the push's between them)
  bool fuse_gyros_ = false;
  Vec9 rate_gain_ = Vec9::Zero();
  double bias_gain_ = 0.0;
  const int64_t *mocap_taken_ = nullptr, *mocap_fresh_ = nullptr;
  const double* mocap_noise_ = nullptr;
  int64_t mocap_uses_ = 0;
  Vec9 mocap_value_ = Vec9::Zero();  // the last motion-capture sample received
  Vec4 rate_ = Vec4::Zero(), acceleration_ = Vec4::Zero();  // the last tick's q̇_p^d, q̈_p^d
  LoopFailure failure_;
};

}  // namespace flypar
