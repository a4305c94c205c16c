"""A run from parts: the same run as simulate's keywords, and parts of one's own plugged in."""

from __future__ import annotations

import numpy as np
import pytest

import flypar
from flypar.control.trajectory_template import TrajectoryTemplate
from flypar.sim import CompiledLoop, SimulationLoop

START_Q_P = flypar.default_configuration()[list(flypar.Q_P)]


@pytest.fixture(scope="module")
def robot():
    return flypar.load_robot()


def _same_log(a: flypar.Result, b: flypar.Result) -> None:
    for name, column in a.arrays().items():
        assert np.array_equal(column, b.arrays()[name]), name


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_run_from_parts_is_the_run_of_the_keywords(robot, engine):
    heavier = flypar.RobotParams(effector_mass=0.6, rotor_time_constant=0.02)
    lag = flypar.Disturbances(measurement_delay=1)
    keywords = flypar.simulate(
        "square", duration=3.5, robot=robot, plant_params=heavier, disturbances=lag,
        noise=2e-3, seed=4, engine=engine,
    )  # fmt: skip
    parts = flypar.Run(
        flypar.Square(t_e=3.0, duration=3.5),
        vehicle=flypar.Vehicle(robot=robot),
        world=flypar.World(params=heavier, disturbances=lag),
        sensors=flypar.SensorSettings(noise=2e-3, seed=4),
        engine=engine,
    ).simulate()
    _same_log(keywords, parts)
    assert parts.summary["plant_differs"] == {
        "effector_mass": [0.5, 0.6],
        "rotor_time_constant": [0.0, 0.02],
    }
    assert parts.summary["seed"] == 4 and parts.summary["scenario"] == "square"


def test_the_push_from_parts_presses_on_the_worlds_first_wall(robot):
    plan = flypar.PushPlan(slide=0.1, slide_time=2.0, hold_time=0.5, tail=0.2)
    keywords = flypar.simulate("push", push=plan, robot=robot)
    parts = flypar.Run(flypar.Push(plan=plan), vehicle=flypar.Vehicle(robot=robot)).simulate()
    _same_log(keywords, parts)
    assert parts.summary["normal_force_error_N"]["rms"] < 0.15


class RollPD:
    """The hover's rotor forces, each drone's roll held at the hover's by a PD torque."""

    def __init__(self, robot, kp=400.0, kd=40.0):
        self.hover = flypar.hover_equilibrium(robot, START_Q_P)
        self.arm, self.inertia, self.kp, self.kd = robot.params.arm_length, 0.01152, kp, kd
        self.resets = 0
        self.times = []

    def reset(self):
        self.resets += 1

    def step(self, t, q9, v9, reference):
        self.times.append(t)
        forces = self.hover.rotor_forces.copy()
        for i, k in enumerate((7, 8)):
            torque = self.inertia * (self.kp * (self.hover.rolls[i] - q9[k]) - self.kd * v9[k])
            forces[4 * i + 1] += torque / (2 * self.arm)
            forces[4 * i + 3] -= torque / (2 * self.arm)
        return forces


def test_a_controller_of_ones_own_flies_the_compiled_plant(robot):
    pd = RollPD(robot)
    loop = flypar.build_loop("stabilise", duration=1.0, robot=robot, controller=pd)
    assert type(loop) is SimulationLoop  # Python's loop around the compiled parts
    assert isinstance(loop.plant, flypar.CompiledPlant)
    loop.run()
    result = loop.result()
    assert pd.resets == 1 and pd.times[:3] == [0.0, 0.001, 0.002] and len(pd.times) == 1001
    s = result.summary
    assert 2.0 < s["effector_error_mm"]["max"] < 15.0  # it holds, coarsely: not the cascade
    hover = pd.hover
    assert np.abs(result.q[-1, 7:] - hover.rolls).max() < 0.02
    # its rotor forces are the log's, and the thrusts are theirs
    per_drone = result.rotor_forces_commanded.reshape(-1, 2, 4).sum(axis=2)
    assert np.allclose(result.thrusts, per_drone, rtol=0, atol=1e-12)
    assert not result.attitude_desired.any()
    reference = flypar.simulate("stabilise", duration=1.0, robot=robot, controller=RollPD(robot),
                                engine="python")  # fmt: skip
    assert np.abs(reference.q - result.q).max() < 1e-9  # the same run on the Python parts


def test_a_bad_controller_of_ones_own_is_named():
    class Short:
        def step(self, t, q9, v9, reference):
            return np.zeros(3)

    with pytest.raises(flypar.InputError, match="at t = 0.000 s: .*controller's rotor forces"):
        flypar.simulate("stabilise", duration=0.1, controller=Short())
    with pytest.raises(flypar.InputError, match="controller must be a flypar.ControllerSettings"):
        flypar.Vehicle(controller="cascade")
    with pytest.raises(flypar.InputError, match="the push needs flypar's force/position control"):
        flypar.Run(flypar.Push(), vehicle=flypar.Vehicle(controller=Short()))


class Wrapped(TrajectoryTemplate):
    """A trajectory of one's own that is flypar's square underneath (evaluate only)."""

    def __init__(self, inner):
        self.inner, self.start, self.end = inner, inner.start, inner.end

    def evaluate(self, times):
        return self.inner.evaluate(times)


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_a_trajectory_of_ones_own_is_followed_as_flypars(robot, engine):
    square = flypar.square(START_Q_P, 3.0, 3.0)
    mine = flypar.Run(flypar.Follow(Wrapped(square), duration=4.0), engine=engine)
    loop = mine.loop()
    assert type(loop) is (CompiledLoop if engine == "compiled" else SimulationLoop)
    loop.run()
    theirs = flypar.simulate("square", duration=4.0, engine=engine)
    _same_log(theirs, loop.result())
    assert loop.result().summary["window_s"] == [3.0, 4.0]
    assert loop.result().summary["scenario"] == "follow"


def test_a_trajectory_of_ones_own_is_checked_by_sampling(robot):
    class Singular(TrajectoryTemplate):
        start, end = 1.0, 3.0

        def evaluate(self, times):
            t = np.clip(np.asarray(times, dtype=float), 1.0, 3.0)
            q = np.tile(START_Q_P, (len(t), 1))
            q[:, 3] += (t - 1.0) / 2.0 * (np.pi - START_Q_P[3])  # q21 to π: the links aligned
            return q, np.zeros_like(q), np.zeros_like(q)

    with pytest.raises(flypar.TrajectoryError, match="singular band") as info:
        flypar.Run(flypar.Follow(Singular())).loop()
    assert 2.5 < info.value.time <= 3.0
    with pytest.raises(flypar.InputError, match="trajectory must be a flypar.Trajectory or have"):
        flypar.Follow(lambda t: None)


def test_a_disturbance_of_ones_own_is_the_built_in_one_when_it_is_the_same(robot):
    push = flypar.Disturbances(tool_force=(0.0, 1.0, 0.0), tool_force_start=0.5)

    def same(t, q9, v9):
        forces = np.zeros((3, 3))
        forces[0] = push.tool_force_at(t)
        return forces

    built_in = flypar.simulate("stabilise", duration=1.5, robot=robot, disturbances=push)
    own = flypar.simulate("stabilise", duration=1.5, robot=robot, forces=same)
    assert np.array_equal(built_in.external_forces, own.external_forces)
    assert np.abs(built_in.q - own.q).max() < 1e-9  # the kernel's loop against Python's


def test_a_disturbance_of_the_state_acts_and_a_bad_one_is_named(robot):
    def drag(t, q9, v9):
        forces = np.zeros((3, 3))
        forces[0] = -2.0 * v9[:3]
        return forces

    dragged = flypar.simulate("square", duration=5.0, robot=robot, forces=drag)
    k = 4000
    assert np.array_equal(dragged.external_forces[k, 0], -2.0 * dragged.v[k, :3])
    assert np.abs(dragged.external_forces[3000:, 0]).max() > 0.05  # it moves, and is dragged
    assert dragged.summary["effector_error_mm"]["rms"] < 3.0
    with pytest.raises(flypar.InputError, match=r"at t = 0.000 s the disturbance gave \(3,\)"):
        flypar.simulate("stabilise", duration=0.1, forces=lambda t, q9, v9: np.zeros(3))
    with pytest.raises(flypar.InputError, match="forces must be a function"):
        flypar.World(forces=3.0)


def test_unknown_and_misplaced_keywords_are_named():
    with pytest.raises(flypar.InputError, match="unknown option 'durtion'.* duration"):
        flypar.build_loop("square", durtion=1.0)
    with pytest.raises(flypar.InputError, match="unknown option 'stepwise'"):
        flypar.sim.run_from("square", stepwise=True)
    with pytest.raises(flypar.InputError, match="t_e must be a positive number of seconds"):
        flypar.Square(t_e=-1.0)
    with pytest.raises(flypar.InputError, match="task must be a flypar.Task"):
        flypar.Run("square")


def test_a_run_longer_than_an_hour_is_refused_before_anything_is_allocated(capsys):
    """1e9 s would ask for terabytes of log: refused by name, on the command line with exit 2."""
    from flypar.cli import main

    with pytest.raises(flypar.InputError, match="duration must be at most 3600 s"):
        flypar.simulate("square", duration=1e9)
    with pytest.raises(flypar.InputError, match="duration must be at most 3600 s"):
        flypar.Flip(duration=3600.5)
    with pytest.raises(SystemExit) as info:
        main(["flip", "--duration", "1e9"])
    assert info.value.code == 2 and "usage: flypar flip" in capsys.readouterr().err


def test_an_edge_time_past_the_hour_and_a_negative_seed_are_refused_by_name(capsys):
    """t_e = 1e6 s once filled 24 GB sampling the square's checks, whatever the duration."""
    from flypar.cli import main

    with pytest.raises(flypar.InputError, match="an edge may last at most 899 s"):
        flypar.simulate("square", t_e=1e6, duration=1.0)
    assert flypar.Square(t_e=899.0).t_e == 899.0
    with pytest.raises(flypar.InputError, match="moves until t = 5e\\+06 s"):
        flypar.simulate(trajectory=flypar.square(START_Q_P, 1.25e6), duration=1.0)
    with pytest.raises(flypar.InputError, match="seed must be a non-negative integer"):
        flypar.simulate("square", seed=-1, duration=0.1)
    for argv in (["square", "--te", "1e6"], ["square", "--seed", "-1"]):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 2 and "usage: flypar square" in capsys.readouterr().err


class Duck:
    """Just the shape the docs give: start, end and evaluate (no base class)."""

    start, end = 1.0, 2.0

    def __init__(self, shape=(4,), bad_time=None):
        self.shape, self.bad_time = shape, bad_time

    def evaluate(self, times):
        times = np.asarray(times, dtype=float)
        q = np.tile(START_Q_P[: self.shape[0]], (len(times), 1))
        if self.bad_time is not None:
            q[times >= self.bad_time, 1] = np.nan
        return q, np.zeros_like(q), np.zeros_like(q)


def test_a_trajectory_of_the_docs_shape_needs_no_base_class_and_a_bad_one_is_named(tmp_path):
    held = flypar.Run(flypar.Follow(Duck(), duration=2.5)).simulate()
    assert held.summary["window_s"] == [1.0, 2.0] and held.summary["scenario"] == "follow"
    _same_log(held, flypar.simulate("stabilise", duration=2.5))  # the same reference: a hold
    assert "fig7_path" in held.save(tmp_path / "run", replay=False)
    with pytest.raises(flypar.InputError, match=r"Duck.evaluate\(times\) must give .*\(\d+, 4\)"):
        flypar.Run(flypar.Follow(Duck(shape=(3,)))).loop()
    with pytest.raises(flypar.InputError, match="Duck.evaluate gives a q_p that is not finite"):
        flypar.Run(flypar.Follow(Duck(bad_time=1.5))).loop()


class Failing:
    """A controller of one's own whose step fails at its third tick."""

    def __init__(self):
        self.calls = 0

    def step(self, t, q9, v9, reference):
        self.calls += 1
        if self.calls == 3:
            return 1 / 0
        return flypar.hover_equilibrium(flypar.load_robot(), START_Q_P).rotor_forces


class WrongSignature:
    def step(self, t):
        return np.zeros(8)


def test_a_controller_of_ones_own_that_fails_is_named_with_the_time():
    with pytest.raises(
        flypar.SimulationError,
        match=r"t = 0\.0020 s: the controller of one's own "
        r"\(Failing\.step\) raised ZeroDivisionError",
    ):
        flypar.simulate("stabilise", duration=0.01, controller=Failing())
    with pytest.raises(flypar.InputError, match=r"WrongSignature\.step\(t\) cannot be called"):
        flypar.simulate("stabilise", duration=0.01, controller=WrongSignature())
