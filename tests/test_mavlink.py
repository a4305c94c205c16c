"""A Setpoint as MAVLink's SET_ATTITUDE_TARGET (flypar.control.mavlink): frames, thrust
normalisation, type masks, and a round trip through pymavlink's own encoder and decoder."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import Rx, Ry, Rz

import flypar
from flypar.control import mavlink as fm
from flypar.control.autopilot import Setpoint
from flypar.errors import InputError, ParameterError

D = np.diag([1.0, -1.0, -1.0])  # a rotation of π about x, written out by hand


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """(w, x, y, z), w ≥ 0, of a rotation, by Pinocchio (independent of the module's own)."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    q = np.array([w, x, y, z])
    return -q if w < 0.0 else q


def _setpoint(rotation=None, level="attitude", rates=(0.0, 0.0, 0.0), thrust=20.0):
    return Setpoint(
        level=level,
        attitude=_quaternion(np.eye(3) if rotation is None else rotation),
        body_rates=np.asarray(rates, dtype=float),
        thrust=thrust,
        torque=np.zeros(3),
    )


def _sent_rotation(fields: dict) -> np.ndarray:
    """R_NED_FRD of the quaternion a message carries, by Pinocchio."""
    w, x, y, z = fields["q"]
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


# --- frames -----------------------------------------------------------------------------


def test_default_frames_are_a_half_turn_about_x():
    """NED north = flypar x, east = −y, down = −z; FRD = FLU turned π about x."""
    assert np.array_equal(fm.WORLD_TO_NED, Rx(np.pi).round(12))
    assert np.array_equal(fm.FLU_TO_FRD, D)
    # the world's up (0, 0, 1) is NED's −down; flypar's y (left of x) is NED's west
    assert fm.WORLD_TO_NED @ [0.0, 0.0, 1.0] == pytest.approx([0.0, 0.0, -1.0])
    assert fm.WORLD_TO_NED @ [0.0, 1.0, 0.0] == pytest.approx([0.0, -1.0, 0.0])
    with pytest.raises(ValueError):
        fm.WORLD_TO_NED[0, 0] = 2.0  # read-only


def test_level_drone_is_the_identity_quaternion():
    fields = fm.attitude_target_fields(_setpoint())
    assert fields["q"] == [1.0, 0.0, 0.0, 0.0]


def test_roll_about_x_stays_the_same_roll_in_ned():
    """R_world_flu = Rx(0.1) → R_NED_FRD = D Rx(0.1) Dᵀ = Rx(0.1): q = (cos .05, sin .05, 0, 0).

    Physically: in flypar the roll lifts the left arm (FLU y) to (0, cos .1, sin .1), so the
    right arm points down; in NED the right arm (FRD y) is R_NED_FRD e_y = (0, cos .1,
    sin .1), with a positive down component: the same right-wing-down roll, positive in
    both conventions."""
    fields = fm.attitude_target_fields(_setpoint(Rx(0.1)))
    assert fields["q"] == pytest.approx([np.cos(0.05), np.sin(0.05), 0.0, 0.0], abs=1e-15)
    R = _sent_rotation(fields)
    assert R == pytest.approx(D @ Rx(0.1) @ D.T, abs=1e-15)
    assert R == pytest.approx(Rx(0.1), abs=1e-15)
    right_arm_world = Rx(0.1) @ [0.0, -1.0, 0.0]  # −(FLU y), in flypar's world
    assert right_arm_world[2] == pytest.approx(-np.sin(0.1))  # below the drone (z up)
    right_arm_ned = R @ [0.0, 1.0, 0.0]  # FRD y, in NED
    assert right_arm_ned == pytest.approx(D @ right_arm_world, abs=1e-15)
    assert right_arm_ned[2] == pytest.approx(np.sin(0.1))  # below the drone (z down)


def test_yaw_about_up_becomes_the_opposite_yaw_about_down():
    """Rz(0.3) (nose turned from x towards y, counter-clockwise seen from above) is NED's
    yaw −0.3: the nose at (cos .3, −sin .3, 0), west of north."""
    fields = fm.attitude_target_fields(_setpoint(Rz(0.3)))
    assert fields["q"] == pytest.approx([np.cos(0.15), 0.0, 0.0, -np.sin(0.15)], abs=1e-15)
    R = _sent_rotation(fields)
    assert R == pytest.approx(Rz(-0.3), abs=1e-15)
    nose_ned = R @ [1.0, 0.0, 0.0]
    assert nose_ned == pytest.approx(D @ (Rz(0.3) @ [1.0, 0.0, 0.0]), abs=1e-15)
    assert np.arctan2(nose_ned[1], nose_ned[0]) == pytest.approx(-0.3)  # heading, N → E


def test_pitch_about_left_becomes_the_opposite_pitch_about_right():
    """Ry(0.2) about flypar's y (left) lowers the nose; NED's pitch about FRD's y (right) is
    then −0.2 (nose down is a negative pitch in FRD)."""
    R = _sent_rotation(fm.attitude_target_fields(_setpoint(Ry(0.2))))
    assert R == pytest.approx(Ry(-0.2), abs=1e-15)
    assert (R @ [1.0, 0.0, 0.0])[2] == pytest.approx(np.sin(0.2))  # nose below: down > 0


def test_any_attitude_maps_by_the_rotation_matrices(rng):
    """Random attitudes (all four Shepperd branches): the sent rotation is D R Dᵀ."""
    for _ in range(200):
        R = pin.exp3(rng.uniform(-np.pi, np.pi, 3))
        q = np.asarray(fm.attitude_target_fields(_setpoint(R))["q"])
        assert q[0] >= 0.0
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        assert q == pytest.approx(_quaternion(D @ R @ D.T), abs=1e-12)
    for R in (Rx(np.pi), Ry(np.pi), Rz(np.pi), np.eye(3)):  # half turns: w = 0 or 1
        assert fm.matrix_quaternion(R) == pytest.approx(_quaternion(R), abs=1e-15)
        assert fm.rotation_matrix(fm.matrix_quaternion(R)) == pytest.approx(R, abs=1e-15)


def test_own_world_to_ned():
    """A motion-capture frame whose x is east and y north (ENU, as MAVROS assumes): a
    drone's nose along flypar's x points east, NED heading +π/2."""
    enu_to_ned = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    fields = fm.attitude_target_fields(_setpoint(), world_to_ned=enu_to_ned)
    s = np.sqrt(0.5)
    assert fields["q"] == pytest.approx([s, 0.0, 0.0, s], abs=1e-15)
    assert _sent_rotation(fields) @ [1.0, 0.0, 0.0] == pytest.approx([0.0, 1.0, 0.0])
    # a roll of 0.1 about flypar's x (here east) is a pitch in NED: about east
    R = _sent_rotation(fm.attitude_target_fields(_setpoint(Rx(0.1)), world_to_ned=enu_to_ned))
    assert R == pytest.approx(enu_to_ned @ Rx(0.1) @ D.T, abs=1e-15)


@pytest.mark.parametrize(
    "matrix, words",
    [
        (np.diag([1.0, 1.0, -1.0]), "reflection"),  # z flipped alone: determinant −1
        (2.0 * np.eye(3), "not a rotation"),
        (Rx(0.1) + 1e-4, "not a rotation"),
        (np.eye(2), "shape"),
        (np.full((3, 3), np.nan), "finite"),
        ("north", "(3, 3)"),
    ],
)
def test_a_non_rotation_world_to_ned_is_refused(matrix, words):
    with pytest.raises(InputError, match="world_to_ned") as info:
        fm.attitude_target_fields(_setpoint(), world_to_ned=matrix)
    assert words in str(info.value)


def test_body_rates_in_frd_are_p_minus_q_minus_r():
    fields = fm.attitude_target_fields(_setpoint(level="rates", rates=(0.1, 0.2, 0.3)))
    assert (fields["body_roll_rate"], fields["body_pitch_rate"], fields["body_yaw_rate"]) == (
        pytest.approx(0.1),
        pytest.approx(-0.2),
        pytest.approx(-0.3),
    )
    # the same angular velocity: ω_frd = R_frd_flu ω_flu, R_frd_flu = Rx(π)
    assert fm.frd_body_rates([0.1, 0.2, 0.3]) == pytest.approx(Rx(np.pi) @ [0.1, 0.2, 0.3])
    # a yaw rate about up (r > 0) turns the nose the way a negative NED yaw rate does
    R0, dt = np.eye(3), 1e-6
    R1 = R0 @ pin.exp3(np.array([0.0, 0.0, 0.3]) * dt)
    ned0, ned1 = (_sent_rotation(fm.attitude_target_fields(_setpoint(R))) for R in (R0, R1))
    omega_frd = pin.log3(ned0.T @ ned1) / dt
    assert omega_frd == pytest.approx([0.0, 0.0, -0.3], abs=1e-6)


# --- thrust -----------------------------------------------------------------------------


def test_thrust_curve_linear():
    curve = fm.ThrustCurve()  # 48 N, factor 0
    assert (curve.max_thrust, curve.factor) == (48.0, 0.0)
    assert curve.normalised(24.0) == 0.5
    assert curve.normalised(12.0) == 0.25
    assert curve.thrust(0.5) == 24.0
    assert curve.thrust(0.25) == 12.0
    assert (curve.normalised(0.0), curve.normalised(48.0)) == (0.0, 1.0)


def test_thrust_curve_half_quadratic():
    """factor 0.5: T = 48 (0.5 u² + 0.5 u); u = 0.5 gives 48 · 0.375 = 18 N."""
    curve = fm.ThrustCurve(max_thrust=48.0, factor=0.5)
    assert curve.thrust(0.5) == pytest.approx(18.0)
    assert curve.normalised(18.0) == pytest.approx(0.5, abs=1e-15)
    # u = 0.2: 48 (0.02 + 0.1) = 5.76 N
    assert curve.thrust(0.2) == pytest.approx(5.76)
    assert curve.normalised(5.76) == pytest.approx(0.2, abs=1e-15)
    assert fm.ThrustCurve(factor=1.0).normalised(12.0) == pytest.approx(0.5)  # √(1/4)


@pytest.mark.parametrize("factor", [0.0, 1e-9, 0.3, 0.5, 1.0])
def test_thrust_curve_round_trip(factor):
    curve = fm.ThrustCurve(max_thrust=30.0, factor=factor)
    for u in np.linspace(0.0, 1.0, 41):
        assert curve.normalised(curve.thrust(u)) == pytest.approx(u, abs=1e-12)
    for thrust in np.linspace(0.0, 30.0, 31):
        assert curve.thrust(curve.normalised(thrust)) == pytest.approx(thrust, abs=1e-12)


def test_thrust_outside_the_range_is_clamped_and_nan_refused():
    curve = fm.ThrustCurve()
    assert curve.normalised(-3.0) == 0.0
    assert curve.normalised(60.0) == 1.0
    assert curve.thrust(1.5) == 48.0
    assert curve.thrust(-0.5) == 0.0
    for bad in (np.nan, np.inf, "20"):
        with pytest.raises(InputError, match="thrust"):
            curve.normalised(bad)
    with pytest.raises(InputError, match="command"):
        curve.thrust(np.nan)
    with pytest.raises(InputError, match="thrust"):
        fm.attitude_target_fields(_setpoint(thrust=float("nan")))


def test_message_thrust_is_the_curve_of_the_setpoint_thrust():
    curve = fm.ThrustCurve(max_thrust=40.0, factor=0.5)
    fields = fm.attitude_target_fields(_setpoint(thrust=15.0), thrust_curve=curve)
    assert fields["thrust"] == pytest.approx(0.5)  # 40 (0.125 + 0.25) = 15 N
    assert fm.attitude_target_fields(_setpoint(thrust=24.0))["thrust"] == 0.5  # the default


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"max_thrust": 0.0}, "max_thrust"),
        ({"max_thrust": -48.0}, "max_thrust"),
        ({"max_thrust": float("inf")}, "max_thrust"),
        ({"max_thrust": "48"}, "max_thrust"),
        ({"factor": -0.1}, "factor"),
        ({"factor": 1.5}, "factor"),
        ({"factor": float("nan")}, "factor"),
        ({"factor": True}, "factor"),
    ],
)
def test_thrust_curve_checks_its_fields(kwargs, field):
    with pytest.raises(ParameterError) as info:
        fm.ThrustCurve(**kwargs)
    assert info.value.field == field


def test_thrust_curve_in_toml(tmp_path):
    curve = fm.ThrustCurve(max_thrust=36.5, factor=0.3)
    path = tmp_path / "thrust.toml"
    curve.save(path)
    assert fm.ThrustCurve.load(path) == curve
    template = fm.ThrustCurve().to_toml(comments=True)
    assert "THR_MDL_FAC" in template and "max_thrust = 48.0" in template
    with pytest.raises(ParameterError, match="did you mean 'factor'"):
        fm.ThrustCurve.from_dict({"facter": 0.2})


def test_thrust_curve_of_the_robot_and_fitted():
    assert fm.ThrustCurve.of(flypar.RobotParams()).max_thrust == 48.0
    assert fm.ThrustCurve.of(flypar.RobotParams(rotor_force_max=9.0), 0.4).factor == 0.4
    truth = fm.ThrustCurve(max_thrust=42.0, factor=0.35)
    u = np.linspace(0.1, 1.0, 10)
    fitted = fm.ThrustCurve.fit(u, [truth.thrust(v) for v in u])
    assert fitted.max_thrust == pytest.approx(42.0, rel=1e-12)
    assert fitted.factor == pytest.approx(0.35, rel=1e-12)
    # noise on a linear curve can fit a slightly negative factor: clipped to 0
    thrusts = 48.0 * u + np.array([0.05, -0.05] * 5)
    assert fm.ThrustCurve.fit(u, thrusts).factor >= 0.0
    with pytest.raises(InputError, match="two distinct"):
        fm.ThrustCurve.fit([0.0, 0.5, 0.5], [0.0, 20.0, 20.0])
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        fm.ThrustCurve.fit([0.5, 1.2], [20.0, 50.0])


# --- type masks and levels --------------------------------------------------------------


def test_type_mask_constants_are_mavlinks():
    """Values of MAVLink common.xml's ATTITUDE_TARGET_TYPEMASK, as in pymavlink."""
    assert fm.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE == 1
    assert fm.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE == 2
    assert fm.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE == 4
    assert fm.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE == 64
    assert fm.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE == 128
    mavlink = pytest.importorskip("pymavlink.dialects.v20.common")
    for name in (
        "ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE",
        "ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE",
        "ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE",
        "ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE",
        "ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE",
    ):
        assert getattr(fm, name) == getattr(mavlink, name), name


def test_type_mask_per_level():
    attitude = fm.attitude_target_fields(_setpoint(level="attitude", rates=(0.1, 0.2, 0.3)))
    assert attitude["type_mask"] == 7  # the three body rates ignored
    assert attitude["type_mask"] == (
        fm.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | fm.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        | fm.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    )
    assert (attitude["body_roll_rate"], attitude["body_pitch_rate"]) == (0.0, 0.0)
    assert attitude["body_yaw_rate"] == 0.0
    rates = fm.attitude_target_fields(_setpoint(level="rates", rates=(0.1, 0.2, 0.3)))
    assert rates["type_mask"] == 0  # attitude, body rates and thrust all used
    assert fm.TYPE_MASKS == {"attitude": 7, "rates": 0}


def test_fields_are_set_attitude_targets():
    fields = fm.attitude_target_fields(
        _setpoint(Rx(0.2), level="rates", rates=(0.1, 0.0, 0.0)),
        time_boot_ms=123456,
        target_system=2,
        target_component=1,
    )
    assert list(fields) == [
        "time_boot_ms",
        "target_system",
        "target_component",
        "type_mask",
        "q",
        "body_roll_rate",
        "body_pitch_rate",
        "body_yaw_rate",
        "thrust",
    ]
    assert (fields["time_boot_ms"], fields["target_system"], fields["target_component"]) == (
        123456,
        2,
        1,
    )
    assert isinstance(fields["q"], list) and len(fields["q"]) == 4
    assert all(type(v) is float for v in fields["q"])
    with pytest.raises(ParameterError, match="uint8"):
        fm.attitude_target_fields(_setpoint(), target_system=256)
    with pytest.raises(ParameterError, match="uint32"):
        fm.attitude_target_fields(_setpoint(), time_boot_ms=2**32)
    with pytest.raises(ParameterError, match="thrust_curve"):
        fm.attitude_target_fields(_setpoint(), thrust_curve=48.0)


def test_torque_level_is_refused():
    with pytest.raises(InputError, match="no SET_ATTITUDE_TARGET form") as info:
        fm.attitude_target_fields(_setpoint(level="torque"))
    message = str(info.value)
    assert "VehicleThrustSetpoint" in message and "VehicleTorqueSetpoint" in message
    assert "ROS 2" in message
    with pytest.raises(InputError, match="'position'"):
        fm.attitude_target_fields(_setpoint(level="position"))


def test_bad_attitude_or_rates_are_refused():
    bad = Setpoint("attitude", np.array([1.0, 0.1, 0.0, 0.0]), np.zeros(3), 20.0, np.zeros(3))
    with pytest.raises(InputError, match="unit quaternion"):
        fm.attitude_target_fields(bad)
    nan = Setpoint("rates", np.array([1.0, 0, 0, 0]), np.array([0.0, np.nan, 0]), 20.0, np.zeros(3))
    with pytest.raises(InputError, match="body_rates"):
        fm.attitude_target_fields(nan)
    ignored = Setpoint("attitude", np.array([1.0, 0, 0, 0]), np.full(3, np.nan), 20.0, np.zeros(3))
    with pytest.raises(InputError, match="body_rates"):  # a failed controller, whatever level
        fm.attitude_target_fields(ignored)


# --- pymavlink --------------------------------------------------------------------------


def test_round_trip_through_pymavlink():
    """pymavlink packs the fields into a MAVLink 2 frame; another MAVLink instance parses
    the bytes back into the same fields (to float32's precision)."""
    common = pytest.importorskip("pymavlink.dialects.v20.common")
    rotation = Rz(0.4) @ Ry(-0.05) @ Rx(0.3)
    fields = fm.attitude_target_fields(
        _setpoint(rotation, level="rates", rates=(0.25, -0.5, 0.125), thrust=21.3),
        thrust_curve=fm.ThrustCurve(max_thrust=46.0, factor=0.4),
        time_boot_ms=987654,
        target_system=2,
        target_component=1,
    )
    sender = common.MAVLink(file=None, srcSystem=255, srcComponent=190)
    frame = common.MAVLink_set_attitude_target_message(**fields).pack(sender)
    assert frame[0] == 0xFD  # MAVLink 2
    receiver = common.MAVLink(file=None)
    parsed = [m for m in (receiver.parse_char(frame[i : i + 1]) for i in range(len(frame))) if m]
    assert len(parsed) == 1
    message = parsed[0]
    assert message.get_type() == "SET_ATTITUDE_TARGET"
    assert (message.get_srcSystem(), message.get_srcComponent()) == (255, 190)
    decoded = common.MAVLink(file=None).decode(bytearray(frame))
    for received in (message, decoded):
        assert set(received.get_fieldnames()) == set(fields)
        for name, value in fields.items():
            got = getattr(received, name)
            if isinstance(value, int):
                assert got == value, name
            else:
                np.testing.assert_allclose(got, value, rtol=1e-6, atol=0.0, err_msg=name)
    assert message.type_mask == 0
    assert message.thrust == pytest.approx(fm.ThrustCurve(46.0, 0.4).normalised(21.3), rel=1e-6)
