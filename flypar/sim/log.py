"""The columns of a run's log: one row per control tick."""

from __future__ import annotations

import numpy as np

#: Columns of the log, in the order of ``Result.arrays()``: name → (shape per tick, unit, meaning).
LOG_COLUMNS = {
    "t": ((), "s", "time of the tick"),
    "q": ((9,), "m, rad", "true q9 = [x, y, z, ψ, θ, φ, q21, φ1, φ2] of the plant"),
    "v": ((9,), "m/s, rad/s", "true dq9/dt"),
    "q_measured": ((9,), "m, rad", "q9 as measured (noise, quantisation)"),
    "q_estimated": ((9,), "m, rad", "q9 as estimated from the measurements"),
    "v_estimated": ((9,), "m/s, rad/s", "dq9/dt as estimated from the measurements"),
    "q_p_desired": ((4,), "m, rad", "desired [y, z, φ, q21]"),
    "roll_desired": ((2,), "rad", "desired drone rolls u_φ1, u_φ2 (eq. 25)"),
    "attitude_desired": ((4,), "rad", "q_a^d = [ψ^d, u_θ, u_φ1, u_φ2]"),
    "thrusts": ((2,), "N", "f1z, f2z (eq. 22/29)"),
    "torques": ((6,), "N·m", "τ (eq. 28)"),
    "rotor_forces_commanded": ((8,), "N", "rotor forces from the controller"),
    "rotor_forces": ((8,), "N", "rotor forces commanded, clipped to the rotor limits"),
    "rotor_forces_applied": (
        (8,),
        "N",
        "rotor forces the plant applied: clipped, then lagged (mean over the tick)",
    ),
    "saturated": ((8,), "bool", "which rotors were clipped at this tick"),
    "external_forces": (
        (3, 3),
        "N",
        "world-frame forces applied on the tool, drone 1's CoM and drone 2's CoM (rows)",
    ),
    "disturbance_estimated": (
        (9,),
        "m/s², rad/s²",
        "the estimator's unexplained acceleration b of q9 (zeros when off)",
    ),
    "contact_force": (
        (3,),
        "N",
        "world-frame force the environment (the walls) applies to the tool, plant truth",
    ),
    "in_contact": ((), "bool", "whether the tool penetrates a wall (plant truth)"),
    "force_desired": (
        (),
        "N",
        "desired normal force, pushing into the wall (0 out of force/position control)",
    ),
    "force_measured": (
        (),
        "N",
        "normal force pushing into the wall as the controller saw it (sensor or estimate)",
    ),
    "effector_error": ((), "m", "distance of the tool from its desired position (x^d = 0)"),
    "q_p_error": ((4,), "m, rad", "q_p − q_p^d"),
    "drone_rates": ((2,), "rad/s", "true drone roll rates φ̇1, φ̇2"),
    "loop_residual": ((), "m, rad", "loop-closure residual of the plant"),
}


#: Columns the autopilot mode adds (:class:`flypar.Offboard`): both drones' rows per tick.
AUTOPILOT_COLUMNS = {
    "setpoint_attitude": (
        (2, 4),
        "–",
        "each drone's attitude setpoint, unit quaternion (w, x, y, z), body to world",
    ),
    "setpoint_rates": ((2, 3), "rad/s", "each drone's body-rate setpoint (feedforward), body"),
    "setpoint_thrust": ((2,), "N", "each drone's collective thrust setpoint"),
    "setpoint_torque": ((2, 3), "N·m", "each drone's torque setpoint (the torque level's)"),
    "autopilot_rates": ((2, 3), "rad/s", "each autopilot's filtered gyro rates"),
    "autopilot_rate_setpoint": (
        (2, 3),
        "rad/s",
        "each autopilot's body-rate setpoint (its attitude loop's output)",
    ),
    "autopilot_integral": ((2, 3), "N·m", "each autopilot's rate-loop integral"),
    "autopilot_torque": (
        (2, 3),
        "N·m",
        "each autopilot's torque (its rate loop's, or the torque level's setpoint), body",
    ),
    "gyro_readings": (
        (2, 3),
        "rad/s",
        "each gyro's last reading (bias and noise included), body: what the estimator fuses",
    ),
}


def new_log(n: int, autopilot: bool = False) -> dict[str, np.ndarray]:
    """The log of a run of ``n + 1`` ticks: every column of :data:`LOG_COLUMNS`, zeros, and
    with ``autopilot`` those of :data:`AUTOPILOT_COLUMNS`."""
    columns = LOG_COLUMNS | (AUTOPILOT_COLUMNS if autopilot else {})
    log = {name: np.zeros((n + 1, *shape)) for name, (shape, _, _) in columns.items()}
    log["saturated"] = np.zeros((n + 1, 8), dtype=bool)
    log["in_contact"] = np.zeros(n + 1, dtype=bool)
    return log


__all__ = ["AUTOPILOT_COLUMNS", "LOG_COLUMNS", "new_log"]
