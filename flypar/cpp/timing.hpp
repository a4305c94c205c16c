// Timings made inside the kernel, for bench/control_tick.py and bench/plant_step.py:
// the tick and the plant step timed in C++, and the floor of the same Pinocchio calls.
#pragma once

#include <vector>

#include "control/cascade.hpp"
#include "world/plant.hpp"

namespace flypar {

// Nanoseconds of each of `repeats` cascade ticks at the given inputs (rows of 21:
// q9, v9, q_p^d; q̇_p^d and q̈_p^d zero) with the estimate b.
std::vector<double> time_ticks(Cascade& cascade, const Mat& states, const Vec9& b);
// Nanoseconds of the bare Pinocchio calls one tick makes (TermsEvaluator::tick_terms),
// at each state of `states` (rows of 18: q9, v9).
std::vector<double> time_tick_floor(const Robot& robot, const Mat& states);
// Nanoseconds of `repeats` plant steps under `rotor_forces`, from (q9, v9).
std::vector<double> time_plant_steps(Plant& plant, const Vec9& q9, const Vec9& v9,
                                     const Vec8& rotor_forces, int repeats);
// Nanoseconds of the bare Pinocchio calls of one RK4 plant step (4 × constraintDynamics,
// frame Jacobian, integrate, loop closure), at the plant's state.
std::vector<double> time_plant_floor(const Robot& robot, const Vec9& q9, const Vec9& v9,
                                     int repeats);

}  // namespace flypar
