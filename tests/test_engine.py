"""The compiled engine (flypar._kernel) against the Python reference it mirrors.

One tick to 1e-10 (relative, with an absolute floor of 1 for values near zero), one
plant step to 1e-12, whole runs to 1e-6 m; the compiled engine's own runs bit for
bit; and the boundary: named errors for bad input, a clear error without the kernel.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import random_q9

import flypar
from flypar import engine
from flypar.control.cascade import CascadeController, ContactReference, ControllerSettings
from flypar.control.estimator import StateEstimator
from flypar.engine import CompiledController, CompiledEstimator, CompiledPlant
from flypar.errors import EngineError, InputError
from flypar.robot.dynamics import tick_terms
from flypar.world.plant import Plant
from flypar.world.sensors import SensorSettings

pytestmark = pytest.mark.skipif(not engine.available(), reason="the compiled engine is not built")

OUTPUT_FIELDS = (
    "rotor_forces",
    "thrusts",
    "torques",
    "attitude_desired",
    "attitude_rate_desired",
    "attitude_acceleration_desired",
    "u_p",
    "u_a",
    "chain_forces",
    "com",
    "predicted_acceleration",
)


def relative_error(a, b) -> float:
    """max |a − b| / max(|b|, 1): relative, with an absolute floor for values near zero."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)))


def tick_inputs(rng, k: int):
    q9 = flypar.default_configuration() + rng.uniform(-0.3, 0.3, 9)
    v9 = rng.uniform(-1.0, 1.0, 9)
    q_p = q9[list(flypar.Q_P)] + rng.uniform(-0.05, 0.05, 4)
    b = rng.uniform(-0.5, 0.5, 9) if k % 2 else None
    force = rng.uniform(-2.0, 2.0, 3) if k % 3 == 0 else None
    contact = None
    if k % 4 == 1:
        touch = q9[:3] if k % 8 == 1 else None
        contact = ContactReference(np.array([0.0, 1.0, 0.0]), 2.0, touch, 0.02, k % 16 != 1)
    return q9, v9, q_p, rng.uniform(-0.2, 0.2, 4), rng.uniform(-0.2, 0.2, 4), b, contact, force


# -- one tick ---------------------------------------------------------------------
def test_the_tick_terms_equal_the_reference(robot, rng):
    controller = CompiledController(robot)
    for _ in range(20):
        q9, v9 = random_q9(rng), rng.uniform(-1.0, 1.0, 9)
        controller.step(q9, v9, q9[list(flypar.Q_P)], np.zeros(4), np.zeros(4))
        compiled, reference = controller.terms, tick_terms(robot, q9, v9)
        for name in ("M_t", "c_t", "c", "J_f", "J_tau", "M_inv_a", "A_tau", "A_tau_pinv"):
            assert relative_error(getattr(compiled, name), getattr(reference, name)) < 1e-10, name
        assert compiled.x_G == pytest.approx(reference.x_G, abs=1e-12)
        assert compiled.vx_G == pytest.approx(reference.vx_G, abs=1e-12)
        b = rng.normal(size=9)
        assert relative_error(compiled.solve_M(b), reference.solve_M(b)) < 1e-10


@pytest.mark.parametrize("mode", ["force", "impedance"])
@pytest.mark.parametrize("keep_torques", [False, True])
def test_one_tick_equals_the_reference(robot, rng, mode, keep_torques):
    """From identical inputs and history: with and without b, contact and a tool force."""
    settings = ControllerSettings(
        interaction=flypar.InteractionSettings(mode=mode), keep_torques=keep_torques
    )
    reference, compiled = CascadeController(robot, settings), CompiledController(robot, settings)
    for k in range(60):  # one sequence: the filters and the force integral carry over
        inputs = tick_inputs(rng, k)
        a, c = reference.step(*inputs), compiled.step(*inputs)
        for name in OUTPUT_FIELDS:
            assert relative_error(getattr(c, name), getattr(a, name)) < 1e-10, (k, name)
        assert (a.contact_force is None) == (c.contact_force is None)
        if a.contact_force is not None:
            assert relative_error(c.contact_force, a.contact_force) < 1e-10
        forces = rng.uniform(0.0, 12.0, 8)
        assert relative_error(compiled.predict(forces), reference.predict(forces)) < 1e-10
        b = rng.normal(size=9)
        assert (
            relative_error(compiled.unexplained_tool_force(b), reference.unexplained_tool_force(b))
            < 1e-10
        )
    reference.reset()
    compiled.reset()
    inputs = tick_inputs(rng, 3)
    assert relative_error(compiled.step(*inputs).u_a, reference.step(*inputs).u_a) < 1e-10


@pytest.mark.parametrize("disturbance", [True, False])
def test_the_estimator_equals_the_reference(rng, disturbance):
    sensor = SensorSettings()
    settings = flypar.EstimatorSettings(disturbance_estimation=disturbance)
    reference = StateEstimator(sensor, 1e-3, settings)
    compiled = CompiledEstimator(sensor, 1e-3, settings)
    for k in range(200):
        measured, a = rng.normal(size=9), (None if k % 7 == 0 else rng.normal(size=9))
        (q_r, v_r), (q_c, v_c) = reference.update(measured, a), compiled.update(measured, a)
        assert relative_error(q_c, q_r) < 1e-12 and relative_error(v_c, v_r) < 1e-12
        assert relative_error(compiled.b, reference.b) < 1e-12


# -- one plant step ------------------------------------------------------------------
@pytest.mark.parametrize(
    "options",
    [
        {},
        {"substeps": 3, "scheme": "rk2"},
        {"scheme": "euler"},
        {"scheme": "rk4-naive"},
        {"rotor_time_constant": 0.02},
        {"environment": [flypar.Wall(point=(0.0, 0.3, 0.0), normal=(0.0, -1.0, 0.0))]},
    ],
    ids=["rk4", "rk2", "euler", "rk4-naive", "rotor-lag", "wall"],
)
def test_one_plant_step_equals_the_reference(robot, rng, options):
    options = dict(options)
    if "rotor_time_constant" in options:  # the lag is the plant's robot's
        lag = options.pop("rotor_time_constant")
        robot = flypar.load_robot(flypar.RobotParams(rotor_time_constant=lag))
    reference, compiled = Plant(robot, **options), CompiledPlant(robot, **options)
    hover = flypar.hover_equilibrium(robot, [0.0, 1.5, np.pi / 3, np.pi / 3])
    for k in range(12):
        q9 = flypar.default_configuration() + rng.uniform(-0.2, 0.2, 9)
        q9[1] = rng.uniform(0.25, 0.35)  # the tool near (and in) the wall, if there is one
        v9 = rng.uniform(-1.0, 1.0, 9)
        if k % 4:  # the lag carries its state over steps; a reset restarts it
            reference.reset(q9, v9)
            compiled.reset(q9, v9)
        external = rng.uniform(-1.0, 1.0, (3, 3)) if k % 2 else None
        forces = hover.rotor_forces + rng.uniform(-3.0, 3.0, 8)  # some beyond the limits
        s_r = reference.step(forces, external_forces=external)
        s_c = compiled.step(forces, external_forces=external)
        for a, b in zip(reference.state, compiled.state, strict=True):
            assert np.abs(a - b).max() < 1e-12
        for a, b in zip(reference.paper_state(), compiled.paper_state(), strict=True):
            assert np.abs(a - b).max() < 1e-12
        assert np.abs(reference.applied_rotor_forces - compiled.applied_rotor_forces).max() < 1e-12
        assert (s_r is None) == (s_c is None)
        if s_r is not None:
            assert s_r.rotors == s_c.rotors
        assert compiled.constraint_residual < 1e-12
        assert relative_error(compiled.contact_force(), reference.contact_force()) < 1e-12
    assert compiled.energy == pytest.approx(reference.energy, rel=1e-12)
    assert compiled.time == pytest.approx(reference.time, abs=1e-15)


def test_a_plant_step_with_wrenches_equals_the_reference(robot, rng):
    reference, compiled = Plant(robot), CompiledPlant(robot)
    wrenches = np.zeros((2, 6))
    wrenches[:, 2] = 12.0
    wrenches[:, 3:] = rng.uniform(-0.1, 0.1, (2, 3))
    for plant in (reference, compiled):
        plant.reset(flypar.default_configuration())
        for _ in range(5):
            plant.step(wrenches=wrenches)
    for a, b in zip(reference.state, compiled.state, strict=True):
        assert np.abs(a - b).max() < 1e-12


# -- whole runs ----------------------------------------------------------------------
def assert_runs_equal(compiled, reference, tolerance=1e-6):
    assert len(compiled.t) == len(reference.t)
    assert np.abs(compiled.effector_error - reference.effector_error).max() < tolerance
    for key in ("effector_error_mm", "phi_error_mrad", "q21_error_mrad", "lateral_x_mm"):
        for stat in ("rms", "max"):
            assert compiled.summary[key][stat] == pytest.approx(
                reference.summary[key][stat], rel=1e-6
            ), (key, stat)


@pytest.fixture(scope="module")
def default_square_without_encoders():
    """The default square (noise ±1e-3, seed 0) with exact joint angles, on both engines."""
    return [
        flypar.simulate("square", encoder_counts=None, engine=e) for e in ("compiled", "python")
    ]


def test_the_default_square_equals_the_reference(default_square_without_encoders):
    compiled, reference = default_square_without_encoders
    assert_runs_equal(compiled, reference, tolerance=1e-9)
    for name in ("q", "v_estimated", "rotor_forces_commanded", "disturbance_estimated"):
        assert np.abs(getattr(compiled, name) - getattr(reference, name)).max() < 1e-8, name
    assert compiled.options.engine == "compiled" and reference.options.engine == "python"


def test_with_encoders_the_engines_agree_until_a_count_flips():
    """Quantised joint angles hide sub-count differences from the feedback, so the unstable
    chain grows the engines' last-bit differences (docs/engine.md); both engines stay on
    the same count for the first second."""
    runs = [flypar.simulate("square", duration=1.0, engine=e) for e in ("compiled", "python")]
    assert np.abs(runs[0].effector_error - runs[1].effector_error).max() < 1e-9
    assert np.abs(runs[0].q_measured[:, 6] - runs[1].q_measured[:, 6]).max() < 1e-9


@pytest.mark.parametrize(
    "options",
    [
        # without encoders: with them the engines part once a count flips, which may come
        # before 2 s (test_with_encoders_the_engines_agree_until_a_count_flips, docs/engine.md)
        {
            "scenario": "stabilise",
            "duration": 2.0,
            "noise": 3e-3,
            "seed": 4,
            "encoder_counts": None,
        },
        {"scenario": "square", "duration": 5.0, "noise": 0.0, "perturbation_compensation": False},
        {
            "scenario": "square",
            "duration": 4.5,
            "encoder_counts": None,
            "plant_params": flypar.RobotParams(rotor_time_constant=0.01),
            "disturbances": flypar.Disturbances(
                tool_force=(0.0, 0.5, -0.3),
                tool_force_start=3.2,
                wind_std=0.2,
                measurement_delay=2,
            ),
        },
        {
            "scenario": "stabilise",
            "duration": 2.5,
            "encoder_counts": None,
            "disturbances": flypar.Disturbances(
                tool_force=(0.0, 0.3, 0.3), tool_force_period=0.7, wind_std=0.1, wind_axes="xyz"
            ),
        },
        {"scenario": "stabilise", "duration": 2.0, "disturbance_observer": False},
        {
            "scenario": "square",
            "duration": 3.5,
            "encoder_counts": None,
            "params": flypar.RobotParams(rotor_time_constant=0.05),
            "plant_params": flypar.RobotParams(rotor_time_constant=0.04),
        },
        {
            "scenario": "square",
            "duration": 3.5,
            "encoder_counts": None,
            "controller": flypar.ControllerSettings(
                lateral_disturbance=True, attitude_feedforward="reference", yaw_gives_way=True
            ),
            "disturbances": flypar.Disturbances(
                tool_force=(0.5, 0.0, 0.0),
                tool_force_start=3.1,
                wind_std=0.3,
                wind_axes="xyz",
            ),
        },
        {
            "scenario": "square",
            "duration": 3.5,
            "encoder_counts": None,
            "plant_params": flypar.RobotParams(effector_mass=0.6),
        },
        {"scenario": "flip", "duration": 6.6, "encoder_counts": None},
    ],
    ids=[
        "stabilise",
        "square-no-noise",
        "disturbed",
        "sinusoid-wind-3d",
        "no-observer",
        "lag-led",
        "lateral-disturbance",
        "heavier",
        "flip-through-the-crossing",
    ],
)
def test_runs_equal_the_reference(options):
    options = dict(options)
    scenario = options.pop("scenario")
    compiled = flypar.simulate(scenario, engine="compiled", **options)
    reference = flypar.simulate(scenario, engine="python", **options)
    assert_runs_equal(compiled, reference)
    for name in ("external_forces", "rotor_forces_applied", "saturated"):
        assert np.allclose(getattr(compiled, name), getattr(reference, name), atol=1e-9), name


def test_a_run_touching_a_wall_equals_the_reference():
    """A floor half a millimetre below the tool's start: the tool sags onto it (sensor on)."""
    wall = flypar.Wall(point=(0.0, 0.0, 1.4995), normal=(0.0, 0.0, 1.0))
    options = {"duration": 4.0, "encoder_counts": None, "environment": [wall]}
    compiled = flypar.simulate("square", engine="compiled", **options)
    reference = flypar.simulate("square", engine="python", **options)
    assert compiled.in_contact.any() and np.abs(compiled.contact_force).max() > 0.5
    assert_runs_equal(compiled, reference)
    assert np.abs(compiled.contact_force - reference.contact_force).max() < 1e-6


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"mode": "impedance"},
        {"sensors": SensorSettings(encoder_counts=None, force_sensor=False)},
    ],
    ids=["force", "impedance", "no-force-sensor"],
)
def test_the_push_equals_the_reference(options):
    """The push with its task (finding the wall, the phases) in the kernel, on a shorter plan."""
    options = {"encoder_counts": None, "push": flypar.PushPlan(slide_time=2.0, hold_time=0.5)} | (
        options
    )
    if "sensors" in options:  # without a sensor the slide works on a smooth wall
        options["environment"] = [flypar.control.interaction.push_wall(friction=0.05)]
    compiled = flypar.simulate("push", engine="compiled", **options)
    reference = flypar.simulate("push", engine="python", **options)
    assert len(compiled.t) == len(reference.t)
    assert compiled.phases == pytest.approx(reference.phases, abs=1e-12)
    assert np.abs(compiled.effector_error - reference.effector_error).max() < 1e-6
    for name in ("contact_force", "force_measured", "force_desired"):
        assert np.abs(getattr(compiled, name) - getattr(reference, name)).max() < 1e-6, name
    assert compiled.summary["normal_force_error_N"]["rms"] == pytest.approx(
        reference.summary["normal_force_error_N"]["rms"], rel=1e-6
    )


def test_the_ceiling_push_equals_the_reference():
    """The push on a ceiling: the flip with its crossing table and exact rolls until the
    approach, then the push's task, in the kernel as in the reference."""
    from dataclasses import replace

    from flypar.control.interaction import ceiling_plan

    options = {
        "encoder_counts": None,
        "push": replace(ceiling_plan(), slide_time=1.0, hold_time=0.3),
    }
    compiled = flypar.simulate("ceiling", engine="compiled", **options)
    reference = flypar.simulate("ceiling", engine="python", **options)
    assert compiled.summary["crossings"]["times_s"] == pytest.approx(
        reference.summary["crossings"]["times_s"], abs=1e-12
    )
    assert compiled.phases == pytest.approx(reference.phases, abs=1e-12)
    assert np.abs(compiled.effector_error - reference.effector_error).max() < 1e-6
    assert np.abs(compiled.contact_force - reference.contact_force).max() < 1e-6


def test_a_push_that_finds_no_wall_stops_as_in_the_reference():
    """A pad too soft to push back 0.1 N: the wall is found (the tool within 1 cm of its
    face), but no touch follows within the touch's time limit: "no contact", on both
    engines, at the same tick."""
    from flypar.control.interaction import TOUCH_TIME_LIMIT

    wall = flypar.control.interaction.push_wall(stiffness=0.5)
    errors = []
    for name in ("compiled", "python"):
        with pytest.raises(flypar.DivergenceError) as caught:
            flypar.simulate("push", environment=[wall], encoder_counts=None, engine=name)
        errors.append(caught.value)
    assert errors[0].reason == errors[1].reason == "no_contact"
    assert str(errors[0]) == str(errors[1])
    found = errors[0].result.phases["found"]
    assert f"the wall was found at t = {found:.3f} s" in str(errors[0])
    assert errors[0].time == pytest.approx(found + TOUCH_TIME_LIMIT, abs=2e-3)


def test_a_divergence_is_reported_as_by_the_reference():
    """Too soft a chain loop: both engines stop at the same tick, with the same message."""
    options = {"duration": 8.0, "gains": flypar.Gains(chain=0.3), "divergence_bound": 0.02}
    errors = []
    for name in ("compiled", "python"):
        with pytest.raises(flypar.DivergenceError) as caught:
            flypar.simulate("square", engine=name, encoder_counts=None, **options)
        errors.append(caught.value)
    assert str(errors[0]) == str(errors[1])
    assert errors[0].reason == errors[1].reason == "tracking_error"
    assert len(errors[0].result.t) == len(errors[1].result.t)


def test_the_same_seed_gives_the_same_log_bit_for_bit():
    first, second = (flypar.simulate("square", duration=4.0, seed=3) for _ in range(2))
    for name, column in first.arrays().items():
        assert np.array_equal(column, second.arrays()[name]), name
    other = flypar.simulate("square", duration=4.0, seed=4)
    assert not np.array_equal(first.q_measured, other.q_measured)


# -- the boundary ----------------------------------------------------------------------
def test_bad_input_is_a_named_error(robot):
    controller, plant = CompiledController(robot), CompiledPlant(robot)
    q9, z = flypar.default_configuration(), np.zeros(4)
    bad = q9.copy()
    bad[4] = np.nan
    with pytest.raises(InputError, match=r"q9\[4\] is nan"):
        controller.step(bad, np.zeros(9), z, z, z)
    with pytest.raises(InputError, match="shape"):
        controller.step(q9[:8], np.zeros(9), z, z, z)
    with pytest.raises(InputError, match="tool_force"):
        controller.step(q9, np.zeros(9), z, z, z, tool_force=[0.0, np.inf, 0.0])
    with pytest.raises(InputError, match="contact"):
        controller.step(q9, np.zeros(9), z, z, z, contact="wall")
    with pytest.raises(InputError, match="rotor_forces"):
        plant.step(np.full(8, np.nan))
    with pytest.raises(InputError, match="external_forces"):
        plant.step(np.zeros(8), external_forces=np.zeros(3))
    with pytest.raises(InputError, match="measured_q9"):
        CompiledEstimator(SensorSettings(), 1e-3).update(np.ones(4))
    # lists and integers are converted, as by the reference
    out = controller.step(list(q9), [0] * 9, list(q9[list(flypar.Q_P)]), [0] * 4, [0] * 4)
    assert np.isfinite(out.rotor_forces).all()


def test_the_compiled_plant_stops_on_a_state_gone_infinite(robot):
    plant = CompiledPlant(robot)
    with pytest.raises(flypar.SimulationError, match="NaN or infinite"):
        plant.step(wrenches=np.full((2, 6), 1e300))


def test_the_compiled_cascade_never_returns_a_silent_nan(robot):
    """At q21 = 0 (the links aligned) or an absurd rate its output is not finite: refused."""
    q9 = flypar.default_configuration()
    singular = q9.copy()
    singular[6] = 0.0
    controller = CompiledController(robot)
    q_p = q9[list(flypar.Q_P)]
    zeros = np.zeros(4)
    with pytest.raises(flypar.SingularityError, match=r"not finite.*\|sin q21\| = 0.000000"):
        controller.step(singular, np.zeros(9), q_p, zeros, zeros)
    with pytest.raises(flypar.SingularityError, match="not finite.*reset"):
        controller.step(q9, np.full(9, 1e300), q_p, zeros, zeros)
    controller.reset()  # its filters forget the bad tick
    out = controller.step(q9, np.zeros(9), q_p, zeros, zeros)
    assert np.all(np.isfinite(out.rotor_forces))


def test_a_kernel_exception_arrives_with_its_message(robot):
    kernel = engine.kernel()
    with pytest.raises(ValueError, match="unknown scheme"):
        kernel.Plant(engine.compiled_robot(robot), 1e-3, 1, "rk5", kernel.Mixer(), [])
    with pytest.raises(ValueError, match="has no joint"):
        kernel.Robot("<robot name='empty'><link name='base'/></robot>", 9.81, 1.0)


def test_an_unknown_engine_is_refused():
    with pytest.raises(InputError, match="unknown engine"):
        flypar.simulate("stabilise", duration=0.1, engine="fortran")


def test_without_the_kernel_flypar_imports_and_the_reference_runs(tmp_path):
    """A build without a compiler: flypar imports, engine="python" runs, "compiled" says how
    to build."""
    script = tmp_path / "no_kernel.py"
    script.write_text(
        "import sys\n"
        "sys.modules['flypar._kernel'] = None  # as if it had not been built\n"
        "import flypar\n"
        "from flypar.errors import EngineError\n"
        "assert not flypar.engine.available()\n"
        "r = flypar.simulate('stabilise', duration=0.05, engine='python')\n"
        "print('python', len(r.t))\n"
        "try:\n"
        "    flypar.simulate('stabilise', duration=0.05)\n"
        "except EngineError as exc:\n"
        "    print('error:', exc)\n"
    )
    out = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, check=True, timeout=120
    ).stdout
    assert "python 51" in out
    assert "error: flypar's compiled engine is not built" in out and "make kernel" in out


def test_a_kernel_built_against_another_pinocchio_is_refused(monkeypatch):
    monkeypatch.setattr(engine.pin, "__version__", "0.0.1")
    with pytest.raises(EngineError, match="built against Pinocchio"):
        engine.kernel()
