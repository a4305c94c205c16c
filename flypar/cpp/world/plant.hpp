// The plant: constrained forward dynamics of the cut chain under the eight rotor forces,
// integrated by Munthe-Kaas RK4 with the loop re-closed at every stage.
// Mirrors flypar/world/plant.py (Plant) and flypar/world/disturbances.py (RotorLag).
#pragma once

#include <optional>
#include <string>

#include <pinocchio/algorithm/proximal.hpp>

#include "robot/allocation.hpp"
#include "world/contact.hpp"
#include "robot/model.hpp"

namespace flypar {

// flypar.world.disturbances.RotorLag: exact first-order lag over a period held constant.
struct RotorLag {
  bool on = false;
  double decay = 0.0, mean_weight = 0.0;
  bool started = false;
  Vec8 forces = Vec8::Zero();
  void reset() { started = false; }
  Vec8 step(const Vec8& command) {
    if (!started) {
      forces = command;
      started = true;
    }
    const Vec8 start = forces;
    const Vec8 mean = command + (start - command) * mean_weight;
    forces = command + (start - command) * decay;
    return mean;
  }
};

// Integration schemes of flypar.world.plant.SCHEMES.
enum class Scheme { RK4, RK2, Euler, RK4Naive };

// A SimulationError of the plant: "nan" or "loop_residual", with its message.
struct PlantFailure {
  std::string reason, message;
  double time = 0.0;
};

class Plant {
 public:
  Plant(RobotPtr robot, double dt, int substeps, Scheme scheme, Mixer mixer, Walls walls);
  void set_rotor_lag(double decay, double mean_weight);
  // Plant.reset from (q9, v9) at `time`.
  void reset(const Vec9& q9, const Vec9& v9, double time);
  // Plant.reset_pinocchio: from Pinocchio's q (17), v (15), drone 2 re-closed.
  void reset_pinocchio(const Vec& q, const Vec& v, double time);
  // Plant.step with rotor forces (clipped, then lagged); external (3, 3) world forces
  // at [tool, drone 1 CoM, drone 2 CoM] or null. Returns a failure, or nothing.
  std::optional<PlantFailure> step(const Vec8& rotor_forces, const Eigen::Matrix3d* external);
  // Plant.step with the two body wrenches (2, 6) applied as given.
  std::optional<PlantFailure> step_wrenches(const Eigen::Matrix<double, 2, 6>& wrenches,
                                            const Eigen::Matrix3d* external);
  // Plant.paper_state
  void paper_state(Vec9& q9, Vec9& v9);
  // Plant.contact_force: the walls' force on the tool now.
  Vec3 contact_force();
  // Plant.energy
  double energy();
  // Plant.acceleration: the constrained acceleration (15) at (q, v).
  const Vec& acceleration(const Vec& q, const Vec& v, const Eigen::Matrix<double, 2, 6>& w,
                          const Eigen::Matrix3d* external);

  const Vec& q() const { return q_; }
  const Vec& v() const { return v_; }
  double time = 0.0;
  double residual = 0.0;
  Vec8 clipped = Vec8::Zero();   // the last command clipped to the limits (N)
  Vec8 applied = Vec8::Zero();   // what the last step applied (N): clipped, then lagged
  Vec8 excess = Vec8::Zero();    // commanded − clipped (N)
  RotorLag lag;
  const Walls& walls() const { return walls_; }
  const Mixer& mixer() const { return mixer_; }

 private:
  void generalized_force(const Vec& q, const Vec& v, const Eigen::Matrix<double, 2, 6>& w,
                         const Eigen::Matrix3d* external);
  void stage(const Vec& q0, const Vec9& theta, const Vec9& v_ind, Vec& q, Vec& v);
  Vec9 dexp_inverse(const Vec9& theta, const Vec9& v_ind) const;
  Vec9 independent(const Vec& x) const;
  std::optional<PlantFailure> advance(double h, const Eigen::Matrix<double, 2, 6>& w,
                                      const Eigen::Matrix3d* external);
  std::optional<PlantFailure> integrate(const Eigen::Matrix<double, 2, 6>& w,
                                        const Eigen::Matrix3d* external);

  RobotPtr robot_;
  pinocchio::Data data_;
  ConstraintDatas constraint_datas_;
  pinocchio::ProximalSettings prox_;
  double dt_;
  int substeps_;
  Scheme scheme_;
  Mixer mixer_;
  Walls walls_;
  int independent_[9];
  pinocchio::FrameIndex external_frames_[3];
  Vec q_, v_, tau_, step_;
  Mat J_;
  bool paper_valid_ = false;
  Vec9 q9_, v9_;
};

}  // namespace flypar
