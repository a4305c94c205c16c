// The Python module flypar._kernel: the compiled engine's classes, bound with nanobind.
// flypar/engine.py is the boundary: it checks every input once (shapes, NaN, ranges)
// and gives these classes the same methods as the Python reference's.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "control/autopilot.hpp"
#include "sim/loop.hpp"
#include "timing.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using namespace flypar;

namespace {

using Array = nb::ndarray<double, nb::numpy, nb::c_contig, nb::device::cpu>;
using BoolArray = nb::ndarray<bool, nb::numpy, nb::c_contig, nb::device::cpu>;
using Wrenches = Eigen::Matrix<double, 2, 6>;

template <typename T>
T* column(nb::dict log, const char* name, size_t rows, size_t width) {
  if (!log.contains(name)) throw std::invalid_argument(std::string("the log has no ") + name);
  auto array = nb::cast<nb::ndarray<T, nb::numpy, nb::c_contig, nb::device::cpu>>(log[name]);
  size_t size = 1;
  for (size_t d = 1; d < array.ndim(); ++d) size *= array.shape(d);
  if (array.shape(0) != rows || size != width)
    throw std::invalid_argument(std::string("the log's column ") + name + " has the wrong shape");
  return array.data();
}

const double* optional_rows(const std::optional<Array>& array, size_t rows, size_t width,
                            const char* name) {
  if (!array) return nullptr;
  if (array->ndim() < 1 || array->shape(0) < rows || array->size() != array->shape(0) * width)
    throw std::invalid_argument(std::string(name) + " has the wrong shape");
  return array->data();
}

// A Loop with the arrays it reads and writes kept alive.
struct LoopHolder {
  nb::object cascade, estimator, plant, task;
  nb::dict log;
  Array reference;
  std::optional<Array> noise, external, force_noise;
  std::unique_ptr<Loop> loop;
  std::unique_ptr<Drones> drones;
  nb::list keep;  // what the drones read: their autopilots, the gyros' draws, the log
};

// A table of ``width`` values per tick that the loop reads (the exact rolls, the crossing):
// its size checked, the array kept alive with the loop, and its data.
static const double* per_tick_table(LoopHolder& h, Array& table, int width, const char* what) {
  if (table.size() != static_cast<size_t>(width) * static_cast<size_t>(h.loop->last_tick() + 1))
    throw std::invalid_argument(std::string(what) + ": one row (" + std::to_string(width) +
                                ") per tick");
  h.keep.append(nb::cast(table));
  return table.data();
}

// One input vector, read without a copy (flypar/engine.py converts anything else).
using Input = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
// ControlOutput's fields in one array (Cascade.step)
constexpr size_t OUTPUT_SIZE = 8 + 2 + 6 + 4 * 6 + 2 + 9 + 3;

template <int N>
Eigen::Matrix<double, N, 1> vector(const Input& x, const char* name) {
  if (x.shape(0) != N)
    throw std::invalid_argument(std::string(name) + " must have " + std::to_string(N) +
                                " entries");
  const Eigen::Matrix<double, N, 1> out = Eigen::Map<const Eigen::Matrix<double, N, 1>>(x.data());
  if (!out.allFinite()) throw std::invalid_argument(std::string(name) + " holds NaN or inf");
  return out;
}

// Inputs arrive checked by flypar/engine.py; this last guard keeps NaN out of the kernel
// (engine.py turns the ValueError into the named InputError).
template <typename T>
void require_finite(const T& x, const char* name) {
  if (!x.allFinite()) throw std::invalid_argument(std::string(name) + " holds NaN or inf");
}
template <typename T>
void require_finite(const std::optional<T>& x, const char* name) {
  if (x) require_finite(*x, name);
}

std::optional<std::tuple<std::string, std::string, double>> as_tuple(
    const std::optional<PlantFailure>& f) {
  if (!f) return std::nullopt;
  return std::make_tuple(f->reason, f->message, f->time);
}

}  // namespace

NB_MODULE(_kernel, m) {
  m.doc() = "flypar's compiled engine on Pinocchio's C++ API (see flypar.engine)";
  m.attr("pinocchio_version") = FLYPAR_PINOCCHIO_VERSION;

  nb::class_<Robot>(m, "Robot")
      .def(nb::init<const std::string&, double, double>(), "urdf_xml"_a, "gravity"_a,
           "drone_mass"_a)
      .def_prop_ro("nq", &Robot::nq)
      .def_prop_ro("nv", &Robot::nv)
      .def("to_pinocchio",
           [](const Robot& r, const Vec9& q9, const Vec9& v9) {
             pinocchio::Data data(r.model);
             Vec q, v;
             to_pinocchio(r, data, q9, v9, q, v);
             return std::make_tuple(q, v);
           })
      .def("from_pinocchio", [](const Robot& r, const Vec& q, const Vec& v) {
        if (q.size() != r.nq() || v.size() != r.nv())
          throw std::invalid_argument("q and v must have nq and nv entries");
        Vec9 q9, v9;
        from_pinocchio(r, q, v, q9, v9);
        return std::make_tuple(q9, v9);
      });

  nb::class_<TickTerms>(m, "TickTerms")
      .def_ro("M_t", &TickTerms::M_t)
      .def_ro("c_t", &TickTerms::c_t)
      .def_ro("c", &TickTerms::c)
      .def_ro("J_f", &TickTerms::J_f)
      .def_ro("J_tau", &TickTerms::J_tau)
      .def_ro("M_inv_a", &TickTerms::M_inv_a)
      .def_ro("A_tau", &TickTerms::A_tau)
      .def_ro("A_tau_pinv", &TickTerms::A_tau_pinv)
      .def_ro("x_G", &TickTerms::x_G)
      .def_ro("vx_G", &TickTerms::vx_G)
      .def_ro("h_G", &TickTerms::h_G)
      .def("solve_M", [](const TickTerms& t, const Vec9& b) -> Vec9 { return t.M_llt.solve(b); })
      .def("solve_J_pT",
           [](const TickTerms& t, const Vec4& b) -> Vec4 { return t.J_pT_lu.solve(b); });

  nb::class_<TermsEvaluator>(m, "TermsEvaluator")
      .def("__init__",
           [](TermsEvaluator* self, std::shared_ptr<Robot> robot) {
             new (self) TermsEvaluator(std::move(robot));
           })
      .def("tick_terms",
           [](TermsEvaluator& e, const Vec9& q9, const Vec9& v9) {
             TickTerms terms;
             e.tick_terms(q9, v9, terms);
             return terms;
           })
      .def(
          "chain_forces",
          [](TermsEvaluator& e, Array q_p, Array qd_p, Array qdd_p, Array out) {
            const size_t n = q_p.size() / 4;
            if (q_p.size() != 4 * n || qd_p.size() != 4 * n || qdd_p.size() != 4 * n ||
                out.size() != 4 * n)
              throw std::invalid_argument("chain_forces: four (N, 4) arrays");
            TickTerms terms;
            Vec9 q9 = Vec9::Zero(), v9 = Vec9::Zero();
            for (size_t k = 0; k < n; ++k) {  // rolls.chain_force_samples: F = M_t q̈_p + c_t
              for (int j = 0; j < 4; ++j) {
                q9[Q_P[j]] = q_p.data()[4 * k + j];
                v9[Q_P[j]] = qd_p.data()[4 * k + j];
              }
              e.chain_terms(q9, v9, terms);
              Eigen::Map<Vec4>(out.data() + 4 * k) =
                  terms.M_t * Eigen::Map<const Vec4>(qdd_p.data() + 4 * k) + terms.c_t;
            }
          },
          "q_p"_a, "qd_p"_a, "qdd_p"_a, "out"_a,
          "F = M_t q̈_p + c_t (N, 4) at each desired chain state, in place (eq. 11)");

  nb::class_<Mixer>(m, "Mixer")
      .def(nb::init<>())
      .def_rw("matrix", &Mixer::matrix)
      .def_rw("inverse", &Mixer::inverse)
      .def_rw("low", &Mixer::low)
      .def_rw("high", &Mixer::high);

  nb::class_<AutopilotConfig>(m, "AutopilotConfig")
      .def(nb::init<>())
      .def_rw("attitude_ticks", &AutopilotConfig::attitude_ticks)
      .def_rw("rate_ticks", &AutopilotConfig::rate_ticks)
      .def_rw("rate_dt", &AutopilotConfig::rate_dt)
      .def_rw("k_att", &AutopilotConfig::k_att)
      .def_rw("k_p", &AutopilotConfig::k_p)
      .def_rw("k_i", &AutopilotConfig::k_i)
      .def_rw("k_d", &AutopilotConfig::k_d)
      .def_rw("integrator_limit", &AutopilotConfig::integrator_limit)
      .def_rw("max_rates", &AutopilotConfig::max_rates)
      .def_rw("inertia", &AutopilotConfig::inertia)
      .def_rw("yaw_weight", &AutopilotConfig::yaw_weight)
      .def_rw("yaw_torque_limit", &AutopilotConfig::yaw_torque_limit)
      .def_rw("gyro_sections", &AutopilotConfig::gyro_sections)
      .def_rw("d_sections", &AutopilotConfig::d_sections)
      .def_rw("mixer", &AutopilotConfig::mixer);

  nb::class_<Autopilot>(m, "Autopilot")
      .def(nb::init<const AutopilotConfig&>(), "config"_a)
      .def("reset", &Autopilot::reset)
      .def(
          "step",
          [](Autopilot& a, const Mat3& attitude, const Vec3& gyro, int level, const Vec4& quaternion,
             const Vec3& body_rates, double thrust, const Vec3& torque) -> Vec4 {
            Setpoint sp;
            sp.level = static_cast<SetpointLevel>(level);
            sp.attitude = quaternion;
            sp.body_rates = body_rates;
            sp.thrust = thrust;
            sp.torque = torque;
            return a.step(attitude, gyro, sp);
          },
          "attitude"_a, "gyro"_a, "level"_a, "quaternion"_a, "body_rates"_a, "thrust"_a, "torque"_a)
      .def_prop_ro("k", &Autopilot::k)
      .def_prop_ro("rate_setpoint", [](const Autopilot& a) -> Vec3 { return a.rate_setpoint(); })
      .def_prop_ro("integral", [](const Autopilot& a) -> Vec3 { return a.integral(); })
      .def_prop_ro("rates", [](const Autopilot& a) -> Vec3 { return a.rates(); })
      .def_prop_ro("torque", [](const Autopilot& a) -> Vec3 { return a.torque(); })
      .def_prop_ro("rotor_forces", [](const Autopilot& a) -> Vec4 { return a.rotor_forces(); });

  nb::class_<ControllerConfig>(m, "ControllerConfig")
      .def(nb::init<>())
      .def_rw("kp_p", &ControllerConfig::kp_p)
      .def_rw("kd_p", &ControllerConfig::kd_p)
      .def_rw("kp_x", &ControllerConfig::kp_x)
      .def_rw("kd_x", &ControllerConfig::kd_x)
      .def_rw("kp_a", &ControllerConfig::kp_a)
      .def_rw("kd_a", &ControllerConfig::kd_a)
      .def_rw("total_mass", &ControllerConfig::total_mass)
      .def_rw("drone_mass", &ControllerConfig::drone_mass)
      .def_rw("offsets", &ControllerConfig::offsets)
      .def_rw("perturbation_compensation", &ControllerConfig::perturbation_compensation)
      .def_rw("keep_torques", &ControllerConfig::keep_torques)
      .def_rw("lateral_disturbance", &ControllerConfig::lateral_disturbance)
      .def_rw("yaw_gives_way", &ControllerConfig::yaw_gives_way)
      .def_rw("dt", &ControllerConfig::dt)
      .def_rw("sections", &ControllerConfig::sections)
      .def_rw("reference_feedforward", &ControllerConfig::reference_feedforward)
      .def_rw("reference_sections", &ControllerConfig::reference_sections)
      .def_rw("exact_feedforward", &ControllerConfig::exact_feedforward)
      .def_rw("mixer", &ControllerConfig::mixer)
      .def_rw("rotor_lag", &ControllerConfig::rotor_lag)
      .def_rw("lag_decay", &ControllerConfig::lag_decay)
      .def_rw("lag_mean_weight", &ControllerConfig::lag_mean_weight)
      .def_rw("lag_lead", &ControllerConfig::lag_lead)
      .def_rw("impedance", &ControllerConfig::impedance)
      .def_rw("normal_damping", &ControllerConfig::normal_damping)
      .def_rw("admittance", &ControllerConfig::admittance)
      .def_rw("force_gain", &ControllerConfig::force_gain)
      .def_rw("force_integral", &ControllerConfig::force_integral)
      .def_rw("integral_limit", &ControllerConfig::integral_limit)
      .def_rw("impedance_stiffness", &ControllerConfig::impedance_stiffness)
      .def_rw("impedance_damping", &ControllerConfig::impedance_damping)
      .def_rw("tare_weight", &ControllerConfig::tare_weight);

  nb::class_<ContactReference>(m, "ContactReference")
      .def(nb::init<>())
      .def_rw("normal", &ContactReference::normal)
      .def_rw("force_desired", &ContactReference::force_desired)
      .def_rw("touched", &ContactReference::touched)
      .def_rw("touch", &ContactReference::touch)
      .def_rw("approach_speed", &ContactReference::approach_speed)
      .def_rw("force_steady", &ContactReference::force_steady);

  nb::class_<Cascade>(m, "Cascade")
      .def("__init__",
           [](Cascade* self, std::shared_ptr<Robot> robot, const ControllerConfig& config) {
             if (config.sections.cols() != 5 || config.sections.rows() < 1)
               throw std::invalid_argument("the filter sections must be an (n, 5) array");
             if (config.reference_feedforward && (config.reference_sections.cols() != 5 ||
                                                  config.reference_sections.rows() < 1))
               throw std::invalid_argument("the reference's filter sections must be (n, 5)");
             new (self) Cascade(std::move(robot), config);
           })
      .def("reset", &Cascade::reset)
      .def(
          "step",
          [](Cascade& c, Input q9, Input v9, Input q_p_d, Input qd_p_d, Input qdd_p_d,
             std::optional<Input> b, const std::optional<ContactReference>& contact,
             std::optional<Input> tool_force, std::optional<Input> rolls,
             std::optional<Input> crossing) {
            const Vec9 q = vector<9>(q9, "q9"), v = vector<9>(v9, "v9");
            const Vec4 p = vector<4>(q_p_d, "q_p_desired"), pd = vector<4>(qd_p_d, "qd_p_desired");
            const Vec4 pdd = vector<4>(qdd_p_d, "qdd_p_desired");
            const std::optional<Vec9> b9 =
                b ? std::optional<Vec9>(vector<9>(*b, "disturbance")) : std::nullopt;
            const std::optional<Vec3> F =
                tool_force ? std::optional<Vec3>(vector<3>(*tool_force, "tool_force"))
                           : std::nullopt;
            const std::optional<Vec6> r =
                rolls ? std::optional<Vec6>(vector<6>(*rolls, "rolls")) : std::nullopt;
            const std::optional<Vec5> x =
                crossing ? std::optional<Vec5>(vector<5>(*crossing, "crossing")) : std::nullopt;
            ControlOutput o;
            c.step(q, v, p, pd, pdd, b9 ? &*b9 : nullptr, contact ? &*contact : nullptr,
                   F ? &*F : nullptr, o, r ? &*r : nullptr, x ? &*x : nullptr);
            // the fields of flypar.control.ControlOutput, in its order, in one array
            double* out = new double[OUTPUT_SIZE];
            Eigen::Map<Eigen::Matrix<double, OUTPUT_SIZE, 1>> m(out);
            m << o.rotor_forces, o.thrusts, o.torques, o.attitude_desired,
                o.attitude_rate_desired, o.attitude_acceleration_desired, o.u_p, o.u_a,
                o.chain_forces, o.com, o.predicted_acceleration, o.contact_force;
            if (!m.allFinite()) {  // never a silent NaN: the state is one the cascade cannot invert
              delete[] out;
              throw std::overflow_error(
                  "the cascade's output is not finite at this state (|sin q21| = " +
                  std::to_string(std::abs(std::sin(q[Q21]))) +
                  "): it is at the Type-2 singularity or out of range");
            }
            nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
            return nb::ndarray<nb::numpy, double, nb::shape<OUTPUT_SIZE>>(out, {OUTPUT_SIZE},
                                                                           owner);
          },
          "q9"_a, "v9"_a, "q_p_desired"_a, "qd_p_desired"_a, "qdd_p_desired"_a,
          "disturbance"_a.none() = nb::none(), "contact"_a.none() = nb::none(),
          "tool_force"_a.none() = nb::none(), "rolls"_a.none() = nb::none(),
          "crossing"_a.none() = nb::none(),
          "the tick's outputs in one array: rotor forces (8), thrusts (2), torques (6), q_a^d, "
          "its rate and acceleration, u_p, u_a, f_u (4 each), CoM (2), q̈9 (9), contact force (3)")
      .def("predict", &Cascade::predict)
      .def_prop_ro("rotor_lag_forces",
                   [](const Cascade& c) -> std::optional<Vec8> {
                     if (!c.config().rotor_lag || !c.rotor_lag().started) return std::nullopt;
                     return c.rotor_lag().forces;
                   })
      .def("unexplained_tool_force", [](const Cascade& c, const Vec9& b) -> Vec3 {
        return c.unexplained_tool_force(b);
      })
      .def_prop_ro("terms", [](const Cascade& c) { return c.terms(); });

  nb::class_<Estimator>(m, "Estimator")
      .def(nb::init<const Vec9&, const Vec9&, const Vec9&, bool, double>(), "position_gain"_a,
           "velocity_gain"_a, "disturbance_gain"_a, "disturbance"_a, "dt"_a)
      .def("reset", &Estimator::reset)
      .def(
          "update",
          [](Estimator& e, const Vec9& measured, const std::optional<Vec9>& acceleration,
             const std::optional<Vec9>& fresh, const std::optional<Vec9>& age) {
            require_finite(measured, "measured_q9");
            require_finite(acceleration, "acceleration");
            bool mask[9];
            if (fresh)
              for (int k = 0; k < 9; ++k) mask[k] = (*fresh)[k] != 0.0;
            e.update(measured, acceleration ? &*acceleration : nullptr, fresh ? mask : nullptr,
                     age ? &*age : nullptr);
            return std::make_tuple(e.q, e.v);
          },
          "measured"_a, "acceleration"_a.none() = nb::none(), "fresh"_a.none() = nb::none(),
          "age"_a.none() = nb::none())
      .def("fuse_rates", &Estimator::fuse_rates, "rates"_a, "gain"_a, "age"_a = 0.0,
           "bias_gain"_a = 0.0)
      .def_ro("rate_bias", &Estimator::rate_bias)
      .def_ro("q", &Estimator::q)
      .def_ro("v", &Estimator::v)
      .def_ro("b", &Estimator::b)
      .def_ro("started", &Estimator::started);

  nb::class_<Wall>(m, "Wall")
      .def(nb::init<>())
      .def_rw("point", &Wall::point)
      .def_rw("n", &Wall::n)
      .def_rw("stiffness", &Wall::stiffness)
      .def_rw("damping", &Wall::damping)
      .def_rw("friction", &Wall::friction)
      .def_rw("top", &Wall::top)
      .def("force", &Wall::force);

  nb::class_<Plant>(m, "Plant")
      .def("__init__",
           [](Plant* self, std::shared_ptr<Robot> robot, double dt, int substeps,
              const std::string& scheme, const Mixer& mixer, const std::vector<Wall>& walls) {
             Scheme s;
             if (scheme == "rk4") s = Scheme::RK4;
             else if (scheme == "rk2") s = Scheme::RK2;
             else if (scheme == "euler") s = Scheme::Euler;
             else if (scheme == "rk4-naive") s = Scheme::RK4Naive;
             else throw std::invalid_argument("unknown scheme " + scheme);
             if (!(dt > 0.0) || substeps < 1)
               throw std::invalid_argument("dt must be > 0 and substeps >= 1");
             new (self) Plant(std::move(robot), dt, substeps, s, mixer, walls);
           })
      .def("set_rotor_lag", &Plant::set_rotor_lag)
      .def("reset", &Plant::reset)
      .def("reset_pinocchio",
           [](Plant& p, const Vec& q, const Vec& v, double time) {
             if (q.size() != p.q().size() || v.size() != p.v().size())
               throw std::invalid_argument("q and v must have nq and nv entries");
             p.reset_pinocchio(q, v, time);
           })
      .def("step",
           [](Plant& p, const Vec8& rotor_forces, const std::optional<Eigen::Matrix3d>& external) {
             require_finite(rotor_forces, "rotor_forces");
             require_finite(external, "external_forces");
             return as_tuple(p.step(rotor_forces, external ? &*external : nullptr));
           })
      .def("step_wrenches",
           [](Plant& p, const Wrenches& w, const std::optional<Eigen::Matrix3d>& external) {
             return as_tuple(p.step_wrenches(w, external ? &*external : nullptr));
           })
      .def("paper_state",
           [](Plant& p) {
             Vec9 q9, v9;
             p.paper_state(q9, v9);
             return std::make_tuple(q9, v9);
           })
      .def("contact_force", &Plant::contact_force)
      .def("energy", &Plant::energy)
      .def("acceleration",
           [](Plant& p, const Vec& q, const Vec& v, const Wrenches& w,
              const std::optional<Eigen::Matrix3d>& external) -> Vec {
             if (q.size() != p.q().size() || v.size() != p.v().size())
               throw std::invalid_argument("q and v must have nq and nv entries");
             return p.acceleration(q, v, w, external ? &*external : nullptr);
           })
      .def_prop_ro("q", [](const Plant& p) -> Vec { return p.q(); })
      .def_prop_ro("v", [](const Plant& p) -> Vec { return p.v(); })
      .def_rw("time", &Plant::time)
      .def_ro("residual", &Plant::residual)
      .def_ro("clipped", &Plant::clipped)
      .def_ro("applied", &Plant::applied)
      .def_ro("excess", &Plant::excess)
      .def_prop_ro("lag_forces", [](const Plant& p) -> std::optional<Vec8> {
        if (!p.lag.on || !p.lag.started) return std::nullopt;
        return p.lag.forces;
      });

  m.def("time_ticks", &time_ticks, "cascade"_a, "states"_a, "b"_a,
        "ns per cascade tick, timed in C++ (rows of states: q9, v9, q_p^d)");
  m.def(
      "time_tick_floor",
      [](std::shared_ptr<Robot> robot, const Mat& states) {
        return time_tick_floor(*robot, states);
      },
      "robot"_a, "states"_a, "ns of the bare Pinocchio calls of one tick, timed in C++");
  m.def("time_plant_steps", &time_plant_steps, "plant"_a, "q9"_a, "v9"_a, "rotor_forces"_a,
        "repeats"_a, "ns per plant step, timed in C++");
  m.def(
      "time_plant_floor",
      [](std::shared_ptr<Robot> robot, const Vec9& q9, const Vec9& v9, int repeats) {
        return time_plant_floor(*robot, q9, v9, repeats);
      },
      "robot"_a, "q9"_a, "v9"_a, "repeats"_a,
      "ns of the bare Pinocchio calls of one RK4 plant step, timed in C++");

  nb::class_<PushPlan>(m, "PushPlan")
      .def(nb::init<>())
      .def_rw("force", &PushPlan::force)
      .def_rw("phi", &PushPlan::phi)
      .def_rw("q21", &PushPlan::q21)
      .def_rw("standoff", &PushPlan::standoff)
      .def_rw("approach_speed", &PushPlan::approach_speed)
      .def_rw("approach_limit", &PushPlan::approach_limit)
      .def_rw("ramp_time", &PushPlan::ramp_time)
      .def_rw("slide", &PushPlan::slide)
      .def_rw("slide_time", &PushPlan::slide_time)
      .def_rw("hold_time", &PushPlan::hold_time)
      .def_rw("release_time", &PushPlan::release_time)
      .def_rw("back_off", &PushPlan::back_off)
      .def_rw("back_off_time", &PushPlan::back_off_time)
      .def_rw("tail", &PushPlan::tail);

  nb::class_<PushTask>(m, "PushTask")
      .def(nb::init<const PushPlan&, const Wall&, const Vec3&, const Vec3&, const Vec4&, double,
                    bool>(),
           "plan"_a, "wall"_a, "n_in"_a, "tangent"_a, "pre_contact"_a, "approach_start"_a,
           "force_sensor"_a)
      .def_prop_ro("phases",
                   [](const PushTask& task) {
                     const PushPhases& p = task.phases();
                     nb::dict out;
                     const std::pair<const char*, double> phases[] = {
                         {"found", p.found},       {"press", p.press},
                         {"slide", p.slide},       {"hold", p.hold},
                         {"back_off", p.back_off}, {"withdraw", p.withdraw},
                         {"end", p.end}};
                     for (const auto& [name, when] : phases)
                       if (!std::isnan(when)) out[name] = when;
                     return out;
                   })
      .def_prop_ro("touch", [](const PushTask& task) -> std::optional<Vec3> {
        if (!task.touched()) return std::nullopt;
        return task.touch();
      });

  nb::class_<LoopHolder>(m, "Loop")
      .def(
          "__init__",
          [](LoopHolder* self, nb::object cascade, nb::object estimator, nb::object plant,
             nb::dict log, int n, Array reference, std::optional<Array> noise,
             double encoder_step, std::optional<Array> external,
             std::optional<Array> force_noise, bool force_sensor, int delay, double dt,
             double divergence_bound, double singularity_threshold, nb::object task) {
            if (n < 0 || delay < 0) throw std::invalid_argument("n and delay must be >= 0");
            const size_t rows = static_cast<size_t>(n) + 1;
            new (self) LoopHolder{cascade, estimator, plant, task, log, reference,
                                  noise, external, force_noise, nullptr, nullptr, nb::list()};
            LoopInputs in;
            in.reference = optional_rows(reference, rows, 12, "reference");
            in.noise = optional_rows(noise, rows, 9, "noise");
            in.encoder_step = encoder_step;
            in.external = optional_rows(external, static_cast<size_t>(n), 9, "external");
            in.force_noise = optional_rows(force_noise, rows, 3, "force_noise");
            in.force_sensor = force_sensor;
            in.delay = delay;
            in.dt = dt;
            in.divergence_bound = divergence_bound;
            in.singularity_threshold = singularity_threshold;
            LogColumns c;
            c.t = column<double>(log, "t", rows, 1);
            c.q = column<double>(log, "q", rows, 9);
            c.v = column<double>(log, "v", rows, 9);
            c.q_measured = column<double>(log, "q_measured", rows, 9);
            c.q_estimated = column<double>(log, "q_estimated", rows, 9);
            c.v_estimated = column<double>(log, "v_estimated", rows, 9);
            c.q_p_desired = column<double>(log, "q_p_desired", rows, 4);
            c.roll_desired = column<double>(log, "roll_desired", rows, 2);
            c.attitude_desired = column<double>(log, "attitude_desired", rows, 4);
            c.thrusts = column<double>(log, "thrusts", rows, 2);
            c.torques = column<double>(log, "torques", rows, 6);
            c.rotor_forces_commanded = column<double>(log, "rotor_forces_commanded", rows, 8);
            c.rotor_forces = column<double>(log, "rotor_forces", rows, 8);
            c.rotor_forces_applied = column<double>(log, "rotor_forces_applied", rows, 8);
            c.external_forces = column<double>(log, "external_forces", rows, 9);
            c.disturbance_estimated = column<double>(log, "disturbance_estimated", rows, 9);
            c.contact_force = column<double>(log, "contact_force", rows, 3);
            c.effector_error = column<double>(log, "effector_error", rows, 1);
            c.q_p_error = column<double>(log, "q_p_error", rows, 4);
            c.drone_rates = column<double>(log, "drone_rates", rows, 2);
            c.loop_residual = column<double>(log, "loop_residual", rows, 1);
            c.saturated = column<bool>(log, "saturated", rows, 8);
            c.in_contact = column<bool>(log, "in_contact", rows, 1);
            c.force_desired = column<double>(log, "force_desired", rows, 1);
            c.force_measured = column<double>(log, "force_measured", rows, 1);
            PushTask* push = task.is_none() ? nullptr : &nb::cast<PushTask&>(task);
            if (push != nullptr && nb::cast<Plant&>(plant).walls().empty())
              throw std::invalid_argument("the push needs a wall in the plant");
            self->loop = std::make_unique<Loop>(
                nb::cast<Cascade&>(cascade), nb::cast<Estimator&>(estimator),
                nb::cast<Plant&>(plant), in, c, n, push);
          },
          "cascade"_a, "estimator"_a, "plant"_a, "log"_a, "n"_a, "reference"_a,
          "noise"_a.none(), "encoder_step"_a, "external"_a.none(), "force_noise"_a.none(),
          "force_sensor"_a, "delay"_a, "dt"_a, "divergence_bound"_a, "singularity_threshold"_a,
          "task"_a.none() = nb::none())
      .def(
          "run",
          [](LoopHolder& h, int begin, int end) {
            nb::gil_scoped_release release;
            return h.loop->run(begin, end);
          },
          "begin"_a, "end"_a)
      .def(
          "set_drones",
          [](LoopHolder& h, nb::object first, nb::object second, int level, int ticks,
             std::optional<Vec3> lead, const Vec3& gyro_bias, double gyro_noise, Array draws_first,
             Array draws_second, nb::dict log, std::optional<Vec9> rate_gain, double bias_gain) {
            if (ticks < 1) throw std::invalid_argument("ticks must be >= 1");
            if (level < 0 || level > 2) throw std::invalid_argument("level must be 0, 1 or 2");
            const size_t rows = nb::len(nb::object(log["t"]));
            AutopilotColumns c;
            c.setpoint_attitude = column<double>(log, "setpoint_attitude", rows, 8);
            c.setpoint_rates = column<double>(log, "setpoint_rates", rows, 6);
            c.setpoint_thrust = column<double>(log, "setpoint_thrust", rows, 2);
            c.setpoint_torque = column<double>(log, "setpoint_torque", rows, 6);
            c.autopilot_rates = column<double>(log, "autopilot_rates", rows, 6);
            c.autopilot_rate_setpoint = column<double>(log, "autopilot_rate_setpoint", rows, 6);
            c.autopilot_integral = column<double>(log, "autopilot_integral", rows, 6);
            c.autopilot_torque = column<double>(log, "autopilot_torque", rows, 6);
            c.gyro_readings = column<double>(log, "gyro_readings", rows, 6);
            Autopilot& a = nb::cast<Autopilot&>(first);
            Autopilot& b = nb::cast<Autopilot&>(second);
            const size_t draws = rows / static_cast<size_t>(a.config().rate_ticks) + 1;
            if (draws_first.size() < 3 * draws || draws_second.size() < 3 * draws)
              throw std::invalid_argument("one gyro draw (3) per rate-loop period of the run");
            h.drones = std::make_unique<Drones>(a, b, static_cast<SetpointLevel>(level), ticks,
                                                lead ? &*lead : nullptr, gyro_bias, gyro_noise,
                                                draws_first.data(), draws_second.data(), c);
            h.keep.append(first);
            h.keep.append(second);
            h.keep.append(draws_first);
            h.keep.append(draws_second);
            h.keep.append(log);
            h.loop->set_drones(h.drones.get(), rate_gain ? &*rate_gain : nullptr, bias_gain);
          },
          "first"_a, "second"_a, "level"_a, "ticks"_a, "lead"_a.none(), "gyro_bias"_a,
          "gyro_noise"_a, "draws_first"_a, "draws_second"_a, "log"_a, "rate_gain"_a.none(),
          "bias_gain"_a = 0.0)
      .def(
          "set_mocap",
          [](LoopHolder& h, nb::ndarray<int64_t, nb::numpy, nb::c_contig> taken,
             nb::ndarray<int64_t, nb::numpy, nb::c_contig> fresh, std::optional<Array> noise) {
            const int rows = h.loop->last_tick() + 1;
            if (fresh.size() != static_cast<size_t>(rows))
              throw std::invalid_argument("set_mocap: one entry of `fresh` per tick");
            int64_t uses = 0, newest = -1;
            for (int k = 0; k < rows; ++k)
              if (fresh.data()[k] >= 0) {
                ++uses;
                newest = std::max(newest, fresh.data()[k]);
              }
            if (newest >= static_cast<int64_t>(taken.size()))
              throw std::invalid_argument("set_mocap: a sample that is not taken");
            for (int64_t m = 0; m <= newest; ++m)
              if (taken.data()[m] < 0 || taken.data()[m] >= rows)
                throw std::invalid_argument("set_mocap: a sample taken outside the run");
            if (noise && noise->size() < static_cast<size_t>(9 * uses))
              throw std::invalid_argument("set_mocap: one noise row (9) per sample used");
            h.keep.append(nb::cast(taken));
            h.keep.append(nb::cast(fresh));
            if (noise) h.keep.append(nb::cast(*noise));
            h.loop->set_mocap(taken.data(), fresh.data(), noise ? noise->data() : nullptr);
          },
          "taken"_a, "fresh"_a, "noise"_a.none())
      .def(
          "set_rolls",
          [](LoopHolder& h, Array rolls) {
            h.loop->set_rolls(per_tick_table(h, rolls, 6, "set_rolls"));
          },
          "rolls"_a)
      .def(
          "set_crossing",
          [](LoopHolder& h, Array crossing) {
            h.loop->set_crossing(per_tick_table(h, crossing, 5, "set_crossing"));
          },
          "crossing"_a)
      .def("start", [](LoopHolder& h) { return h.loop->start(); })
      .def(
          "act",
          [](LoopHolder& h, int k, int count, const Vec8& action, bool residual,
             double force_max, Array observation) {
            if (observation.size() < 30) throw std::invalid_argument("observation too small");
            ActionStep step;
            {
              nb::gil_scoped_release release;
              step = h.loop->act(k, count, action, residual, force_max);
              h.loop->observe(step.k, observation.data());
            }
            return std::make_tuple(step.k, step.reward, step.terminated, step.truncated);
          },
          "k"_a, "count"_a, "action"_a, "residual"_a, "force_max"_a, "observation"_a)
      .def(
          "observe",
          [](const LoopHolder& h, int k, Array observation) {
            if (observation.size() < 30) throw std::invalid_argument("observation too small");
            h.loop->observe(k, observation.data());
          },
          "k"_a, "observation"_a)
      .def("finish", [](LoopHolder& h, int k) { h.loop->finish(k); }, "k"_a)
      .def(
          "reward", [](const LoopHolder& h, int k, double force_max) {
            return h.loop->reward(k, force_max);
          },
          "k"_a, "force_max"_a)
      .def_prop_ro("last_tick", [](const LoopHolder& h) { return h.loop->last_tick(); })
      .def_prop_ro("failure", [](const LoopHolder& h) {
        const LoopFailure& f = h.loop->failure();
        return std::make_tuple(f.rows, f.reason, f.message, f.value);
      });

  // flypar/envs/vector.py, FlyparVectorEnv.step: Loop.act for each robot, on `threads` threads
  // with the GIL released. Row i of each array is robot i's; `active[i]` false skips it.
  m.def(
      "act_batch",
      [](std::vector<LoopHolder*> loops, nb::ndarray<int, nb::numpy, nb::c_contig> k,
         int count, Array actions, bool residual, double force_max, Array observations,
         Array rewards, BoolArray terminated, BoolArray truncated, BoolArray active,
         int threads) {
        const long n = static_cast<long>(loops.size());
        const size_t width = n > 0 ? observations.size() / static_cast<size_t>(n) : 0;
        if (k.size() != static_cast<size_t>(n) || actions.size() != 8 * loops.size() ||
            rewards.size() != loops.size() || terminated.size() != loops.size() ||
            truncated.size() != loops.size() || active.size() != loops.size() || width < 30)
          throw std::invalid_argument("act_batch: one row per robot in every array");
        for (LoopHolder* h : loops)
          if (h == nullptr || !h->loop) throw std::invalid_argument("act_batch: no loop");
        nb::gil_scoped_release release;
#pragma omp parallel for num_threads(threads) schedule(static)
        for (long i = 0; i < n; ++i) {
          if (!active.data()[i]) continue;
          const Vec8 action = Eigen::Map<const Vec8>(actions.data() + 8 * i);
          const ActionStep step = loops[i]->loop->act(k.data()[i], count, action, residual,
                                                      force_max);
          loops[i]->loop->observe(step.k, observations.data() + width * i);
          k.data()[i] = step.k;
          rewards.data()[i] = step.reward;
          terminated.data()[i] = step.terminated;
          truncated.data()[i] = step.truncated;
        }
      },
      "loops"_a, "k"_a, "count"_a, "actions"_a, "residual"_a, "force_max"_a,
      "observations"_a, "rewards"_a, "terminated"_a, "truncated"_a, "active"_a, "threads"_a);
}
