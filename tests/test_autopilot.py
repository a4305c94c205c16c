"""The drones' own autopilots (flypar.control.autopilot): their loops, checks, both engines."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import flypar
from flypar.control.autopilot import (
    Autopilot,
    AutopilotSettings,
    Setpoint,
    body_rates,
    quaternion_wxyz,
    ticks_per_period,
    tuned_inertia,
)
from flypar.control.offboard import Offboard, drone_setpoints
from flypar.engine import CompiledAutopilot
from flypar.errors import ParameterError
from flypar.robot.dynamics import tick_terms
from flypar.robot.model import default_configuration

PARAMS = flypar.RobotParams()
INERTIA = np.array([0.07, 0.5, 0.4])


def _setpoint(level="attitude", roll=0.0, pitch=0.0, yaw=0.0, thrust=20.0, rates=None, torque=None):
    rotation = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    return Setpoint(
        level,
        quaternion_wxyz(rotation),
        np.zeros(3) if rates is None else np.asarray(rates, float),
        thrust,
        np.zeros(3) if torque is None else np.asarray(torque, float),
    )


def test_tilt_comes_before_yaw():
    """A pure roll error gives a roll rate of K_roll times it; a pure yaw error only the
    yaw weight's share, K_yaw times it (PX4's reduced attitude)."""
    pilot = Autopilot(AutopilotSettings(), PARAMS, INERTIA, 1e-3)
    level = np.eye(3)
    roll = pilot.attitude_loop(level, quaternion_wxyz(pin.rpy.rpyToMatrix(0.1, 0.0, 0.0)))
    # 2 vec(q_e) = 2 sin(0.05) about x: K_roll times it
    assert roll == pytest.approx([6.5 * 2 * np.sin(0.05), 0.0, 0.0], abs=1e-12)
    yaw = pilot.attitude_loop(level, quaternion_wxyz(pin.rpy.rpyToMatrix(0.0, 0.0, 0.2)))
    # the target turns by K_yaw/K_roll of the yaw, then K_roll on it: K_yaw 2 sin(w 0.1)/w
    w = 2.8 / 6.5
    assert yaw == pytest.approx([0.0, 0.0, 6.5 * 2 * np.sin(w * 0.1)], abs=1e-12)
    assert yaw[2] == pytest.approx(2.8 * 0.2, rel=0.01)


def test_rate_loop_integrates_to_its_limit_and_clamps_yaw():
    """A constant rate error winds the integral up at I K_I e per second, up to its bound;
    the yaw torque stays within its bound whatever the error."""
    s = AutopilotSettings(gyro_noise=0.0)
    pilot = Autopilot(s, PARAMS, INERTIA, 1e-3)
    torque = pilot.rate_loop(np.zeros(3), np.array([0.1, 0.0, 0.0]))
    assert pilot.integral[0] == pytest.approx(0.07 * s.rate_i[0] * 0.1 * 2e-3)
    assert torque[0] == pytest.approx(0.07 * s.rate_p[0] * 0.1 + pilot.integral[0])
    for _ in range(20000):
        torque = pilot.rate_loop(np.zeros(3), np.array([5.0, 0.0, 3.0]))
    assert pilot.integral[0] == pytest.approx(s.integrator_limit[0])
    assert pilot.integral[2] == pytest.approx(s.integrator_limit[2])
    assert torque[2] == pytest.approx(s.yaw_torque_limit)


def test_loops_run_at_their_rates():
    """At 1 kHz the attitude loop (250 Hz) updates every 4th call, the rate loop (500 Hz)
    every 2nd; between them the rotor forces are held."""
    pilot = Autopilot(AutopilotSettings(), PARAMS, INERTIA, 1e-3)
    sp = _setpoint(roll=0.05)
    forces = [pilot.step(np.eye(3), np.full(3, 0.01 * k), sp).copy() for k in range(8)]
    assert np.array_equal(forces[0], forces[1]) and np.array_equal(forces[2], forces[3])
    assert not np.array_equal(forces[1], forces[2])
    assert pilot.attitude_ticks == 4 and pilot.rate_ticks == 2


def test_torque_level_mixes_the_setpoint():
    """At the torque level the autopilot's loops are bypassed: its rotor forces are the
    mixer's inverse of the setpoint's thrust and torques."""
    pilot = Autopilot(AutopilotSettings(), PARAMS, INERTIA, 1e-3)
    sp = _setpoint("torque", thrust=20.0, torque=[0.3, -0.2, 0.05])
    forces = pilot.step(np.eye(3), np.zeros(3), sp)
    wrench = flypar.robot.allocation.mixer_matrix(PARAMS) @ forces
    assert wrench == pytest.approx([20.0, 0.3, -0.2, 0.05], abs=1e-12)


@pytest.mark.parametrize("level", ["attitude", "rates", "torque"])
def test_compiled_autopilot_equals_the_reference(level):
    """The kernel's autopilot gives the reference's rotor forces, tick by tick, on a drone
    that tilts, turns and spins with a noisy gyro."""
    s = AutopilotSettings()
    python = Autopilot(s, PARAMS, INERTIA, 1e-3)
    compiled = CompiledAutopilot(s, PARAMS, INERTIA, 1e-3)
    rng = np.random.default_rng(3)
    for k in range(400):
        t = k * 1e-3
        attitude = pin.rpy.rpyToMatrix(0.3 * np.sin(5 * t), 0.1 * np.cos(3 * t), 0.2 * t)
        gyro = rng.normal(0.0, 0.5, 3)
        sp = _setpoint(
            level,
            roll=0.2 * np.cos(4 * t),
            pitch=-0.05,
            yaw=0.1,
            thrust=15.0 + np.sin(t),
            rates=[0.4, -0.1, 0.05],
            torque=[0.2 * np.sin(t), 0.1, -0.02],
        )
        a = python.step(attitude, gyro, sp)
        b = compiled.step(attitude, gyro, sp)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.integral, python.integral, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.rate_setpoint, python.rate_setpoint, rtol=0, atol=1e-12)


def test_rates_must_divide_the_control_rate():
    """Every rate divides the 1 kHz control rate a whole number of times: 400 Hz is refused
    with the nearest rates that do."""
    assert ticks_per_period("outer_rate", 250.0, 1e-3) == 4
    with pytest.raises(ParameterError, match="nearest are 333.3.* and 500 Hz"):
        ticks_per_period("rate_loop_rate", 400.0, 1e-3)
    with pytest.raises(ParameterError, match="rate_loop_rate"):
        Autopilot(AutopilotSettings(rate_loop_rate=400.0), PARAMS, INERTIA, 1e-3)
    with pytest.raises(ParameterError, match="positive"):
        Offboard(outer_rate=-50.0)
    with pytest.raises(ParameterError, match="at most the autopilot's rate loop"):
        Offboard(outer_rate=1000.0)


@pytest.mark.parametrize(
    "change, culprit",
    [
        ({"attitude_gain": (25.0, 6.5, 2.8)}, "attitude_gain"),  # as fast as its rate loop
        ({"rate_p": (400.0, 30.0, 40.0)}, "rate_p"),  # beyond what 500 Hz samples
        ({"gyro_cutoff_hz": 300.0}, "gyro_cutoff_hz"),
        ({"integrator_limit": (-1.0, 1.0, 1.0)}, "integrator_limit"),
        ({"gyro_noise": float("nan")}, "gyro_noise"),
        ({"inertia": (1.0, 2.0)}, "inertia"),
        ({"inertia": "None"}, "inertia"),
        ({"attitude_gain": "652"}, "attitude_gain"),  # not three gains, however it iterates
        ({"attitude_gain": 6.5}, "attitude_gain"),  # one gain for three axes: say all three
        ({"gyro_bias": [0.01, 0.0, "x"]}, "gyro_bias"),
    ],
)
def test_unstable_or_bad_settings_are_refused(change, culprit):
    with pytest.raises(ParameterError) as info:
        AutopilotSettings(**change)
    assert info.value.field == culprit


def test_settings_round_trip_through_toml(tmp_path):
    settings = AutopilotSettings(attitude_gain=(8.0, 8.0, 3.0), gyro_noise=0.01)
    path = tmp_path / "autopilot.toml"
    settings.save(path)
    assert AutopilotSettings.load(path) == settings
    path.write_text("atitude_gain = [1, 2, 3]\n")
    with pytest.raises(ParameterError, match="did you mean 'attitude_gain'"):
        AutopilotSettings.load(path)


def test_tuned_inertia_is_the_drones_share_of_the_robot():
    """Each drone's roll carries its own roll's apparent inertia (above the drone's own
    0.01152 kg·m², below that plus m_d d² about its joint); pitch and yaw carry half
    the assembled robot's, which is far above a drone's own."""
    q9 = default_configuration()
    inertia = tuned_inertia(tick_terms(flypar.load_robot(), q9, np.zeros(9)))
    m, d = PARAMS.drone_mass, PARAMS.joint_offset
    assert 0.01152 < inertia[0] <= 0.01152 + m * d * d + 1e-9
    assert inertia[0] == pytest.approx(inertia[3], rel=1e-3)  # the pose is all but symmetric
    assert inertia[1] == pytest.approx(inertia[4]) and inertia[2] == pytest.approx(inertia[5])
    assert inertia[2] > 10 * 0.0218  # yaw: the drones are 0.6 m and more apart


def test_setpoints_carry_the_cascade_tick():
    """The setpoints' attitude is Rz(ψ^d) Ry(u_θ) Rx(u_φi), their thrust and torques those
    of the cascade's rotor forces."""
    robot = flypar.load_robot()
    controller = flypar.CascadeController(robot)
    q9 = default_configuration()
    out = controller.step(q9, np.zeros(9), q9[[1, 2, 5, 6]], np.zeros(4), np.zeros(4))
    sp1, sp2 = drone_setpoints(out, controller.mixer, "torque")
    x, y, z, w = pin.Quaternion(pin.rpy.rpyToMatrix(out.attitude_desired[3], 0.0, 0.0)).coeffs()
    assert sp2.attitude == pytest.approx(np.sign(w) * np.array([w, x, y, z]), abs=1e-12)
    wrench = controller.mixer.matrix @ out.rotor_forces[:4]
    assert sp1.thrust == pytest.approx(wrench[0]) and sp1.torque == pytest.approx(wrench[1:])
    rates = body_rates(0.1, 0.0, 0.0, np.array([1.0, 0.0, 0.0]))
    assert rates == pytest.approx([1.0, 0.0, 0.0])


# -- whole runs in the autopilot mode --------------------------------------------------------
LAGGING = flypar.RobotParams(rotor_time_constant=0.03)


@pytest.mark.parametrize("level, rate", [("torque", 250.0), ("attitude", 100.0), ("rates", 50.0)])
def test_the_kernels_autopilot_loop_equals_the_reference(level, rate):
    """The whole autopilot-mode loop in the kernel (offboard estimator and cascade at the outer
    rate, both autopilots and gyros every period) gives the reference's log."""
    offboard = flypar.Offboard(outer_rate=rate, setpoints=level)
    runs = [
        flypar.simulate("square", duration=0.6, params=LAGGING, engine=e, offboard=offboard)
        for e in ("python", "compiled")
    ]
    python, compiled = runs
    for name in ("q", "q_estimated", "v_estimated", "rotor_forces_commanded", "rotor_forces"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(python, name), atol=1e-9)
    for name, column in python.autopilot.items():
        np.testing.assert_allclose(compiled.autopilot[name], column, atol=1e-8, err_msg=name)
    # the offboard outputs are held between outer periods, the autopilots' are not
    ticks = int(round(1000 / rate))
    held = np.repeat(python.q_estimated[:1], ticks - 1, axis=0)
    assert np.array_equal(python.q_estimated[1:ticks], held)
    assert python.summary["autopilot"]["setpoints"] == level


def test_the_offboard_controller_runs_without_the_simulator():
    """OffboardController, driven from a loop of one's own (a plant, sensors, both autopilots
    stepped by hand), flies exactly what simulate() flies in the autopilot mode."""
    from flypar.control.offboard import Drones
    from flypar.control.trajectory import SQUARE_START, square
    from flypar.world.plant import Plant
    from flypar.world.sensors import Sensors, SensorSettings

    offboard = flypar.Offboard(outer_rate=100.0, setpoints="attitude")
    simulated = flypar.simulate(
        "square", duration=0.3, params=LAGGING, engine="python", offboard=offboard
    )
    robot = flypar.load_robot(LAGGING)
    q0 = default_configuration()
    trajectory = square(q0[[1, 2, 5, 6]], 3.0, SQUARE_START)
    controller = flypar.offboard_controller(robot, offboard, trajectory=trajectory, engine="python")
    inertia = tuned_inertia(tick_terms(robot, q0, np.zeros(9)))
    drones = Drones(offboard, LAGGING, inertia, 1e-3, seed=0)  # the firmware, simulated here
    plant, sensors = Plant(robot), Sensors(SensorSettings())
    plant.reset(q0)
    for k in range(len(simulated.t) - 1):
        q9, v9 = plant.paper_state()
        if k % 10 == 0:  # every outer period: the measurement in, the setpoints out
            measured, reported = sensors.measure(q9), drones.reported_forces()
            gyro = drones.readings if drones.read else None  # their telemetry, read_at old
            setpoints = controller.update(
                k * 1e-3, measured, None, reported, gyro=gyro, gyro_at=drones.read_at * 1e-3
            )
            drones.send(setpoints)
        forces = drones.step(q9, v9)
        assert np.array_equal(forces, simulated.rotor_forces_commanded[k])
        plant.step(forces)
    assert np.array_equal(plant.paper_state()[0], simulated.q[-1])


def test_an_autopilot_mode_that_does_not_fit_is_refused():
    with pytest.raises(flypar.InputError, match="controller of one's own"):
        flypar.Vehicle(
            controller=object.__new__(type("Own", (), {"step": lambda *a: None})),
            offboard=flypar.Offboard(),
        )
    with pytest.raises(ParameterError, match="setpoints"):
        flypar.Offboard(setpoints="thrust")
    with pytest.raises(ParameterError, match="outer_rate"):
        flypar.Offboard(outer_rate=120.0)  # 8.33 ticks of 1 ms
    with pytest.raises(ParameterError, match="at least 25 Hz"):
        flypar.Offboard(outer_rate=20.0)
    assert ticks_per_period("outer_rate", 333.333, 1e-3) == 3  # 1000/3 Hz, as it is typed


def test_the_cli_flies_the_autopilot_mode_and_refuses_bad_rates(tmp_path, capsys):
    from flypar.cli import main

    out = tmp_path / "run"
    code = main(
        ["stabilise", "--autopilot", "--outer-rate", "100", "--setpoints", "attitude",
         "--rotor-lag", "0.03", "--duration", "0.3", "--out", str(out), "--quiet"]
    )  # fmt: skip
    assert code == 0
    assert "autopilots: attitude setpoints at 100 Hz" in capsys.readouterr().out
    assert (out / "fig9_autopilot.png").exists()
    with np.load(out / "log.npz") as log:
        assert log["setpoint_attitude"].shape == (301, 2, 4)
    with pytest.raises(SystemExit) as info:  # argparse's usage line and exit 2
        main(["stabilise", "--autopilot", "--outer-rate", "400", "--out", str(tmp_path / "bad")])
    assert info.value.code == 2
    assert "nearest are 333.333 Hz (1000/3) and 500 Hz" in capsys.readouterr().err
    assert main(["stabilise", "--setpoints", "rates", "--out", str(tmp_path / "bad")]) == 2
    assert "give --autopilot with it" in capsys.readouterr().err
    toml = tmp_path / "autopilot.toml"
    assert main(["autopilot", "--template"]) == 0
    toml.write_text(capsys.readouterr().out.replace("gyro_noise = 0.005", "gyro_noise = 0.01"))
    assert AutopilotSettings.load(toml).gyro_noise == 0.01


# -- the numbers: the square (t_e = 3 s, noise ±1e-3, seed 0), rotors of 30 ms known, gyros on --
def _autopilot_square(rate, level="torque", **options):
    offboard = flypar.Offboard(outer_rate=rate, setpoints=level)
    result = flypar.simulate("square", params=LAGGING, offboard=offboard, **options)
    return result.summary["effector_error_mm"]["rms"]


@pytest.mark.parametrize("rate, bound", [(250.0, 2.0), (100.0, 3.0), (50.0, 6.0)])
def test_the_square_on_autopilots_at_each_outer_rate(rate, bound):
    """Torque setpoints (the default level): ≤ 2, 3 and 6 mm at 250, 100 and 50 Hz (measured
    1.02, 1.34 and 1.58 mm); the direct mode at 1 kHz gives 1.2 mm with these rotors."""
    assert _autopilot_square(rate) <= bound


def test_attitude_and_thrust_alone_fly_the_square():
    """SET_ATTITUDE_TARGET's attitude and thrust and nothing else, at 100 Hz: the chain's load
    torque is held by the autopilots' integrals alone, ≤ 10 mm (measured 6.2)."""
    assert _autopilot_square(100.0, "attitude") <= 10.0


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_a_plant_ten_percent_off_its_model_on_autopilots(factor):
    """Tool, drones and links 10 % lighter or heavier than the model, at 100 Hz: ≤ 4 mm
    (measured 2.8 and 1.6)."""
    p = LAGGING
    plant = flypar.RobotParams(
        rotor_time_constant=0.03,
        effector_mass=p.effector_mass * factor,
        drone_mass=p.drone_mass * factor,
        link_mass=p.link_mass * factor,
    )
    assert _autopilot_square(100.0, plant_params=plant) <= 4.0


def test_the_push_on_autopilots():
    """The push (2 N on the block) with torque setpoints at 250 Hz: force error RMS ≤ 0.2 N
    (measured 0.06) and the contact never lost."""
    result = flypar.simulate("push", params=LAGGING, offboard=flypar.Offboard(outer_rate=250.0))
    assert result.summary["normal_force_error_N"]["rms"] <= 0.2
    assert result.summary["contact_losses"]["count"] == 0


@pytest.mark.parametrize("rate", [100.0, 50.0])
def test_ideal_sensors_fly_the_autopilot_mode(rate):
    """Noise-free sensors: the offboard estimator's gains stop at a 1 µm sensor
    (OFFBOARD_STD_FLOOR), so that it is not deadbeat; at 100 and 50 Hz a deadbeat estimate
    made the rolls oscillate and the square diverge. It then flies no worse than with noise."""
    noisy = _autopilot_square(rate)
    assert _autopilot_square(rate, noise=0.0) <= noisy


def test_the_summary_counts_what_the_autopilots_could_not_fly():
    """The autopilots leave the rotor limits to the rotors: the run's clipping record counts
    their ticks beyond them, and the yaw record their own torques."""
    offboard = flypar.Offboard(outer_rate=100.0, setpoints="attitude")
    result = flypar.simulate("square", params=LAGGING, offboard=offboard)
    assert result.summary["saturation"]["ticks"] > 0
    assert (result.rotor_forces_commanded < 0.0).any()  # asked for, then clipped
    assert result.rotor_forces.min() >= 0.0
    assert np.abs(result.autopilot["gyro_readings"]).max() > 0.0


def test_the_offboard_controller_refuses_times_that_make_no_sense():
    start = flypar.default_configuration()
    controller = flypar.offboard_controller(trajectory=flypar.hold(start[[1, 2, 5, 6]]))
    controller.update(0.0, start)
    with pytest.raises(ParameterError, match="finite time"):
        controller.update(float("nan"), start)
    with pytest.raises(ParameterError, match="goes back"):
        controller.update(-0.004, start)
    with pytest.raises(ParameterError, match="gyro_at"):
        controller.update(0.004, start, gyro=np.zeros((2, 3)), gyro_at=1.0)
    with pytest.raises(ParameterError, match="gyro's range"):
        controller.update(0.004, start, gyro=np.full((2, 3), 100.0))
    stamps = np.full(9, np.nan)  # nothing new: the readings there are not read, NaN allowed
    first, _ = controller.update(0.004, np.full(9, np.nan), measured_at=stamps)
    assert np.isfinite(first.thrust) and np.all(np.isfinite(controller.estimator.q))
