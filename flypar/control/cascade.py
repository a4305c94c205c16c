"""The paper's cascaded feedback-linearisation controller (§4, eq. 19–29).

One tick, at the measured state (q9, v9):

1. Passive-chain loop (slow, eq. 21–22, 25): the PD law ``u_p`` on q_p, the
   planar forces ``f_u = M_t u_p + c_t`` the drones must apply at their joints
   (eq. 11, with ``M_t, c_t`` from Pinocchio), the thrusts
   ``f_iz = −sin φi f_uiy + cos φi f_uiz`` (eq. 22) and the drone rolls that
   point the thrusts along ``f_ui``: ``u_φi = atan2(−f_uiy, f_uiz)`` (eq. 25,
   corrected: the printed ``atan2(f_uiy, −f_uiz)`` asks for a negative thrust,
   see ``docs/derivations.md``).
2. Lateral loop (eq. 19–20): the pitch ``u_θ = m_t (−k_px x_G − k_dx ẋ_G) /
   (cos φ1 f1z + cos φ2 f2z)`` that steers the CoM back to the plane x = 0
   (eq. 20 corrected: m_t multiplies).
3. Attitude loop (fast, eq. 27–28): ``q_a^d = [0, u_θ, u_φ1, u_φ2]``, its first
   and second time derivatives by filtered numerical differentiation (§5.1),
   the PD law ``u_a``, and the torques ``τ = A_τ⁺ (u_a + M_inv,a c −
   M_inv,a J_fᵀ f)`` with the minimum-norm pseudo-inverse (eq. 28).
4. Perturbation handling (eq. 29, switchable): ``f_iz += m_d d_i φ̈_i`` with φ̈_i
   the roll acceleration the attitude loop commands (``u_a``).
5. The mixer's inverse turns (f, τ) into the eight rotor forces.

Disturbance cancellation: given the state estimator's estimate ``b`` (9,) of the
acceleration the model does not explain (:mod:`flypar.control.estimator`), the chain
loop asks the model for ``u_p − b_p`` (eq. 22) and the attitude loop for
``u_a − b_a`` (eq. 28): the inversion then produces ``u`` on the robot the model
is not. (The lateral loop keeps eq. 20: the tool's unexplained x acceleration is
not the CoM's, and feeding it back there makes the pitch oscillate on a robot
whose tool is lighter than its model's.)

Force/position control (:class:`ContactReference`, given while the tool is in
contact): along the wall's normal the chain loop regulates the contact force,
along the wall it keeps tracking q_p^d. The force the environment applies to the
tool, ``F`` (3,), enters the inversion as a known generalized force: its q9
components are ``[F; 0]`` (the tool's position is q9's first three coordinates),
so eq. (11) gains ``− J_p⁻ᵀ [F_y, F_z, 0, 0]`` (from eq. 7) and eq. (28) ``− M_inv,a [F; 0]``.
Along the normal that force is the one the controller wants (the desired force
plus the force loop, :class:`InteractionSettings`); along the wall it is the one
measured (friction, cancelled).

Every matrix comes from Pinocchio at the measured state, each tick, through
:func:`flypar.robot.dynamics.tick_terms`. This module is the readable reference of the
cascade; :class:`flypar.engine.CompiledController` runs the same tick in the compiled
engine (``flypar/cpp/control/cascade.cpp``), and the tests hold the two equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..config import TomlSettings
from ..errors import ParameterError, SingularityError
from ..robot.allocation import Mixer
from ..robot.dynamics import passive_chain_terms, tick_terms, total_mass
from ..robot.model import PHI1, PHI2, Q_A, Q_P
from ..robot.robot import Robot
from ..validation import as_vector, check_non_negative, check_positive
from ..world.disturbances import RotorLag
from .crossing import damped_chain_forces
from .filters import FilteredDerivative


def pd_gains(natural_pulsation: float, damping: float = 1.0) -> tuple[float, float]:
    """(K_p, K_d) = (ωn², 2 ζ ωn) of a second-order loop (paper §5.1)."""
    return natural_pulsation**2, 2.0 * damping * natural_pulsation


@dataclass(frozen=True)
class Gains(TomlSettings):
    """Natural pulsations (rad/s) of the loops; each loop has damping ``damping``.

    Each loop's PD gains are ``K_p = ωn²``, ``K_d = 2 ζ ωn`` (paper §5.1). Read
    them from TOML with :meth:`load` (``flypar gains --template`` prints one).
    """

    toml_title = "flypar controller gains: natural pulsations (rad/s)"

    roll: float = 20.0
    """ωn of the drone rolls φ1, φ2, attitude loop (rad/s)."""
    yaw_pitch: float = 7.0
    """ωn of ψ and θ, attitude loop (rad/s)."""
    chain: float = 3.0
    """ωn of the passive chain q_p = [y, z, φ, q21] (rad/s)."""
    lateral: float = 2.0
    """ωn of the CoM along x, lateral loop (rad/s)."""
    damping: float = 1.0
    """ζ, damping ratio of every loop (1 = critical)."""

    def __post_init__(self) -> None:
        for name in ("roll", "yaw_pitch", "chain", "lateral", "damping"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(name, value, "gain must be a number")
            if not (np.isfinite(value) and value > 0.0):
                raise ParameterError(name, value, "gain must be a positive number")
            object.__setattr__(self, name, float(value))

    def attitude(self, lead: float = 1.0, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """(K_pa, K_da) diagonals (4,) for q_a = [ψ, θ, φ1, φ2].

        ``lead`` is the gain k ≥ 1 by which the command leads lagging rotors
        (:class:`RotorLagModel`; 1: rotors that do not lag): it multiplies the roll loop's
        measurement noise in the rotor commands, and the rolls' ωn becomes
        ``roll / k^(1/3)`` so that those commands keep off the rotor limits
        (docs/control.md, "Rotors that lag"). ``dt`` is the control period (s): a roll
        loop sampled that slowly keeps ``ωn dt ≤`` :data:`SAMPLED_ROLL_LIMIT` (at 1 kHz
        the bound is 250 rad/s and nothing changes; at 50 Hz it is 12.5 rad/s).
        """
        kp_yp, kd_yp = pd_gains(self.yaw_pitch, self.damping)
        roll = min(self.roll / lead ** (1.0 / 3.0), SAMPLED_ROLL_LIMIT / dt)
        kp_r, kd_r = pd_gains(roll, self.damping)
        return np.array([kp_yp, kp_yp, kp_r, kp_r]), np.array([kd_yp, kd_yp, kd_r, kd_r])


#: Largest ωn dt (–) of the rolls' sampled PD: beyond it the loop's sample-and-hold and its
#: one period of delay cost the square more than the lower gain (measured at 50 Hz, with
#: rotors of 30 ms: docs/autopilot.md, "The outer rate").
SAMPLED_ROLL_LIMIT = 0.25
#: Where the attitude loop's feedforward comes from (ControllerSettings.attitude_feedforward).
ATTITUDE_FEEDFORWARDS = ("measured", "reference", "exact")
#: Force/position control modes of the chain loop in contact.
INTERACTION_MODES = ("force", "impedance")


@dataclass(frozen=True)
class InteractionSettings:
    """How the chain loop regulates the contact force along the wall's normal.

    Along the normal the tool's motion is a velocity loop,
    ``u_n = −normal_damping (ṗ_n − v_a − admittance · e)`` with ``e = F_d − F`` the
    error of the measured normal force and ``v_a`` the reference's approach speed:
    before the touch it moves the tool in, in contact it damps the motion.
    ``"force"`` (direct force control) adds the push ``F_d + force_gain · e +
    force_integral · ∫e`` (the integral runs in contact only, bounded by
    ``integral_limit``). ``"impedance"`` makes the tool, from the touch on, a spring
    of ``impedance_stiffness`` and a damper of ``impedance_damping`` about a set point
    ``F_d / K`` behind the point of touch, without force feedback.
    """

    mode: str = "force"
    normal_damping: float = 3.0
    """Gain (1/s) of the normal velocity loop (above ≈ 8/s it meets the drones' roll lag)."""
    admittance: float = 5e-3
    """Speed (m/s) per newton of force error of that loop's reference (m/(N·s))."""
    force_gain: float = 0.0
    """Proportional force feedback (dimensionless), force mode."""
    force_integral: float = 1.5
    """Integral action on the force error (1/s), force mode."""
    integral_limit: float = 10.0
    """Bound (N) on the integral term (anti-windup)."""
    impedance_stiffness: float = 100.0
    """K (N/m), impedance mode."""
    impedance_damping: float = 40.0
    """D (N·s/m), impedance mode."""
    tare_time: float = 0.5
    """Time constant (s) of the low-pass of the disturbance estimate whose normal part at
    the tool, followed while the tool flies free and held from the touch on, is the model's
    own error there (its weight, on a ceiling): cancelled through the contact (0: none, the
    force loop alone)."""

    def __post_init__(self) -> None:
        if self.mode not in INTERACTION_MODES:
            raise ParameterError("mode", self.mode, f"must be one of {INTERACTION_MODES}")
        for name in (
            "normal_damping",
            "admittance",
            "force_gain",
            "force_integral",
            "integral_limit",
            "impedance_stiffness",
            "impedance_damping",
            "tare_time",
        ):
            check_non_negative(name, getattr(self, name))

    def tare_weight(self, dt: float) -> float:
        """The weight (–) of each tick's estimate in the tare's low-pass, sampled every
        ``dt`` (s): ``1 − exp(−dt / tare_time)``; 0 without a tare."""
        return 0.0 if self.tare_time == 0.0 else 1.0 - math.exp(-dt / self.tare_time)


@dataclass(frozen=True)
class ContactReference:
    """What the chain loop needs at one tick of force/position control.

    normal : (3,) unit vector into the wall (the direction the tool pushes along).
    force_desired : the normal force to apply (N, ≥ 0, pushing into the wall).
    touch : (3,) where the tool touched the wall (m), the impedance's reference;
        ``None`` before the touch (the tool then moves in, pushing nothing).
    approach_speed : the speed (m/s) towards the wall the normal velocity loop adds
        to its reference (the approach before the touch, fading out after it).
    """

    normal: np.ndarray
    force_desired: float
    touch: np.ndarray | None = None
    approach_speed: float = 0.0
    force_steady: bool = True
    """Whether the desired force is steady (not ramping): the integral runs only then."""


@dataclass(frozen=True)
class ControllerSettings:
    """Everything that tunes the cascade.

    ``derivative_filter_order`` and ``derivative_cutoff_hz`` set the Butterworth
    filters of the numerical derivatives of q_a^d (§5.1).
    """

    gains: Gains = field(default_factory=Gains)
    perturbation_compensation: bool = True
    """Eq. (29): add m_d d_i φ̈_i to the thrusts."""
    derivative_filter_order: int = 2
    derivative_cutoff_hz: float = 2.0
    dt: float = 1e-3
    """Control period (s)."""
    interaction: InteractionSettings = field(default_factory=InteractionSettings)
    """Force/position control in contact."""
    yaw_gives_way: bool = False
    """When a drone's four rotor forces do not fit the limits, its yaw moment gives way
    first (:meth:`Mixer.yaw_gives_way`): the drone keeps its thrust and its roll and pitch
    torques, as autopilots' mixers do. Off: each rotor is clipped (the paper's)."""
    lateral_disturbance: bool = False
    """Cancel the estimated out-of-plane disturbance in the lateral loop too: the CoM's
    unexplained x acceleration ``(M b)_x / m_t``, the CoM aimed where the tool stays at
    x = 0 under the pitch that cancels it. Off (the default): eq. (20) as the paper
    has it. It pays with the estimator's x, ψ and θ disturbance rates raised
    (docs/robustness.md, "Out of the plane")."""
    attitude_feedforward: str = "exact"
    """Where the attitude loop's feedforward q̇_a^d, q̈_a^d comes from. ``"measured"``
    (the paper's, §5.1): the filtered derivatives of q_a^d itself, whose rolls (eq. 25)
    follow the measured chain, so that the feedforward carries feedback, lagged by the
    2 Hz filter. ``"reference"``: the filtered derivatives of the rolls eq. (25) gives for
    the reference alone, ``f_u = M_t q̈_p^d + c_t`` at the desired chain (q_p^d, q̇_p^d):
    a smooth signal, filtered at ``reference_cutoff_hz`` with little lag, and the pitch's
    from the lateral loop's model of the CoM (:meth:`CascadeController.pitch_derivatives`)
    (docs/control.md, "The attitude's feedforward"). q_a^d itself, the PD's target, is the
    same in both. ``"exact"``: the drones' exact rolls of the reference, the centrifugal force
    included (:mod:`flypar.control.rolls`), given to :meth:`CascadeController.step` as
    ``rolls`` each tick: their rates and accelerations are the feedforward, unfiltered, and
    each roll target of eq. (25) is tilted by the roll condition's angle
    ``asin(m_d d_i φ̇_i^d² / |f_ui|)`` (docs/agility.md). The pitch's feedforward is the
    paper's (``"measured"``), and so is a whole tick without ``rolls``."""
    reference_cutoff_hz: float = 10.0
    """Cut-off (Hz) of the filters of the ``"reference"`` feedforward."""
    rotor_response_time: float = 0.01
    """τ_r (s): when the model's rotors lag (``RobotParams.rotor_time_constant`` T > 0), the
    command leads the needed forces so that the rotors, as the lag model has them, reach
    them with this time constant instead of T (docs/control.md, "Rotors that lag"); at or
    above T: no lead, the needed forces are commanded as they are."""
    keep_torques: bool = False
    """When a drone's four rotor forces do not fit the limits, shift them all by one
    amount: the drone keeps its torques (its attitude) and gives up thrust. Off: each
    rotor is clipped by the plant (the paper's). The push scenario turns it on."""
    crossing_band: float = 0.1
    """s_b (–): where a plan crossing the Type-2 singularity has ``|sin q21^d| < s_b``, the
    chain loop solves eq. (7) damped about the plan's joint forces (:mod:`.crossing`)."""
    crossing_damping: float = 0.05
    """λ_0 (m): the damping of that solve where the links align (J_p's smallest singular
    value is 0.18 |sin q21| m for the default robot)."""

    def __post_init__(self) -> None:
        for name, kind in (("gains", Gains), ("interaction", InteractionSettings)):
            value = getattr(self, name)
            if not isinstance(value, kind):
                raise ParameterError(name, value, f"must be a flypar.{kind.__name__}")
        check_non_negative("rotor_response_time", self.rotor_response_time)
        check_positive("crossing_band", self.crossing_band)
        check_positive("crossing_damping", self.crossing_damping)
        if self.crossing_band >= 1.0:
            raise ParameterError(
                "crossing_band", self.crossing_band, "must lie in (0, 1): |sin q21|"
            )
        check_positive("reference_cutoff_hz", self.reference_cutoff_hz)
        if self.attitude_feedforward not in ATTITUDE_FEEDFORWARDS:
            raise ParameterError(
                "attitude_feedforward",
                self.attitude_feedforward,
                f"must be one of {ATTITUDE_FEEDFORWARDS}",
            )


@dataclass(frozen=True)
class ControlOutput:
    """What one tick computed (all at the measured state)."""

    rotor_forces: np.ndarray
    """(8,) commanded rotor forces (N), before any clipping."""
    thrusts: np.ndarray
    """(2,) f = [f1z, f2z] (N), eq. (22) or (29)."""
    torques: np.ndarray
    """(6,) τ (N·m), eq. (28)."""
    attitude_desired: np.ndarray
    """(4,) q_a^d = [ψ^d, u_θ, u_φ1, u_φ2] (rad)."""
    attitude_rate_desired: np.ndarray
    """(4,) filtered dq_a^d/dt (rad/s)."""
    attitude_acceleration_desired: np.ndarray
    """(4,) filtered d²q_a^d/dt² (rad/s²)."""
    u_p: np.ndarray
    """(4,) auxiliary input of the chain loop (eq. 21)."""
    u_a: np.ndarray
    """(4,) auxiliary input of the attitude loop (eq. 27)."""
    chain_forces: np.ndarray
    """(4,) [f_u1; f_u2] (N), eq. (22)."""
    com: np.ndarray
    """(2,) x_G (m) and ẋ_G (m/s)."""
    predicted_acceleration: np.ndarray
    """(9,) q̈9 the model predicts under the rotor forces clipped to their limits (eq. 15)
    and the measured contact force (when a force sensor measures it)."""
    contact_force: np.ndarray | None = None
    """(3,) the environment's force on the tool as the controller saw it (measured, or
    estimated from ``b``); ``None`` out of contact."""


def model_acceleration(terms, mixer: Mixer, rotor_forces: np.ndarray, F=None) -> np.ndarray:
    """The model's q̈9 (9,) (eq. 15) at a tick's ``terms`` under ``rotor_forces`` (8,) (N),
    clipped to the rotor limits, and the tool force ``F`` (3,) (N, world) if known: the
    state estimator's prediction."""
    wrench = mixer.wrenches(mixer.clip(rotor_forces)[0])
    generalized = terms.J_f.T @ wrench[:, 2] + terms.J_tau.T @ wrench[:, 3:].ravel()
    if F is not None:
        generalized[:3] += F
    return terms.solve_M(generalized - terms.c)


class CascadeController:
    """The cascade of paper §4 for one robot; call :meth:`step` once per control period."""

    def __init__(self, robot: Robot, settings: ControllerSettings | None = None) -> None:
        self.robot = robot
        self.settings = ControllerSettings() if settings is None else settings
        s = self.settings
        self._kp_p, self._kd_p = pd_gains(s.gains.chain, s.gains.damping)
        self._kp_x, self._kd_x = pd_gains(s.gains.lateral, s.gains.damping)
        self.rotor_lag = RotorLagModel.of(robot.params.rotor_time_constant, s)
        """The model's rotor lag (``None`` for the paper's instantaneous rotors)."""
        self._kp_a, self._kd_a = s.gains.attitude(
            1.0 if self.rotor_lag is None else self.rotor_lag.lead, s.dt
        )
        self._total_mass = total_mass(robot)
        self._drone_mass = robot.params.drone_mass
        self._offsets = np.array(robot.params.offsets)
        self.mixer = Mixer(robot.params)
        self._q_p, self._q_a, self._rolls = list(Q_P), list(Q_A), [PHI1, PHI2]
        self._fy, self._fz = [0, 2], [1, 3]  # rows of f_u: each drone's y and z force
        self._E_tool = np.eye(9)[:, :3]  # q9's tool position columns
        self._attitude_derivative = FilteredDerivative(
            s.derivative_filter_order, s.derivative_cutoff_hz, s.dt, 4, second=True
        )
        self._reference_derivative = None
        if s.attitude_feedforward == "reference":
            self._reference_derivative = FilteredDerivative(
                s.derivative_filter_order, s.reference_cutoff_hz, s.dt, 4, second=True
            )
        self._started = False
        self._force_integral = 0.0
        self._in_contact = False
        self._terms = None
        self._tool_force = None
        self._roll_rates = None  # the exact rolls' rates at this tick (attitude_feedforward)
        self._crossing = None  # [λ², f_p^d] at this tick of a planned crossing
        self._held_b = None  # b's chain part, held through a planned crossing
        self._slow_b = None  # b low-passed over InteractionSettings.tare_time
        self._tare_weight = s.interaction.tare_weight(s.dt)
        self._tare = None  # the model's normal force error at the tool, held in contact (3,)

    def reset(self) -> None:
        """Forget the filters' history (the next tick starts them at rest)."""
        self._started = False
        self._force_integral = 0.0
        self._in_contact = False
        self._held_b = None
        self._slow_b = None
        self._tare = None
        if self.rotor_lag is not None:
            self.rotor_lag.reset()

    def step(
        self,
        q9: ArrayLike,
        v9: ArrayLike,
        q_p_desired: ArrayLike,
        qd_p_desired: ArrayLike,
        qdd_p_desired: ArrayLike,
        disturbance: ArrayLike | None = None,
        contact: ContactReference | None = None,
        tool_force: ArrayLike | None = None,
        rolls: ArrayLike | None = None,
        crossing: ArrayLike | None = None,
    ) -> ControlOutput:
        """One tick at the measured ``q9``, ``v9`` (9,) towards q_p^d and its derivatives (4,).

        ``disturbance`` (9,) is the estimated acceleration the model does not explain
        (m/s², rad/s²; :attr:`StateEstimator.b`), cancelled in the dynamic inversion;
        ``None``: none (the paper's controller). ``contact``: force/position control
        along its normal (``None``: position control). ``tool_force`` (3,): the force
        the environment applies to the tool (N, world) as a force sensor measures it;
        the model's prediction includes it, and the inversion cancels it (along the
        wall only, in force/position control). Without it the force is estimated
        from ``disturbance`` in force/position control. ``rolls`` (6,): the reference's
        exact rolls ``[φ_1, φ_2, φ̇_1, φ̇_2, φ̈_1, φ̈_2]`` (rad, rad/s, rad/s²;
        :meth:`RollProfile.at <flypar.control.rolls.RollProfile.at>`), used with
        ``attitude_feedforward = "exact"``. ``crossing`` (5,): ``[λ², f_p^d]`` (m², N) of a
        plan through the Type-2 singularity at this tick
        (:func:`~flypar.control.crossing.crossing_table`): with λ² > 0 the chain loop
        solves eq. (7) damped about the plan's joint forces f_p^d.
        """
        b = None if disturbance is None else as_vector(disturbance, 9, "disturbance")
        q9 = as_vector(q9, 9, "q9")
        v9 = as_vector(v9, 9, "v9")
        q_p_d = as_vector(q_p_desired, 4, "q_p_desired")
        qd_p_d = as_vector(qd_p_desired, 4, "qd_p_desired")
        qdd_p_d = as_vector(qdd_p_desired, 4, "qdd_p_desired")
        terms = self._terms = tick_terms(self.robot, q9, v9)  # Pinocchio, at the measured state
        F_known = None if tool_force is None else as_vector(tool_force, 3, "tool_force")
        F_inv, F_seen = F_known, None
        exact = None
        if rolls is not None and self.settings.attitude_feedforward == "exact":
            exact = as_vector(rolls, 6, "rolls")
        self._roll_rates = None if exact is None else exact[2:4]
        self._crossing = None
        if crossing is not None:
            crossing = as_vector(crossing, 5, "crossing")
            self._crossing = crossing if crossing[0] > 0.0 else None
        if b is not None:
            self._low_pass(b)
        if self._crossing is None:
            self._held_b = None
        elif b is not None:  # through the crossing the chain loop cancels b as it entered it
            if self._held_b is None:
                self._held_b = b[self._q_p].copy()
            b = b.copy()
            b[self._q_p] = self._held_b
        if contact is None:
            self._in_contact = False
            self._tare = None
            u_p, f_u, f, u_phi = self.chain_loop(terms, q9, v9, q_p_d, qd_p_d, qdd_p_d, b, F_inv)
        else:  # force/position control: the normal part of u_p and of the tool's force replaced
            u_p = self.chain_feedback(q9, v9, q_p_d, qd_p_d, qdd_p_d)
            b, F_seen, F_inv, u_p[:2] = self.interaction(
                terms, q9, v9, u_p[:2], b, F_known, contact
            )
            f_u, f, u_phi = self.chain_forces(terms, q9, u_p, b, F_inv)
        b_lateral = b if self.settings.lateral_disturbance else None
        u_theta = self.lateral_loop(terms, q9, f, b_lateral)
        q_a_d = np.array([0.0, u_theta, u_phi[0], u_phi[1]])
        qd_a_d, qdd_a_d = self.attitude_filters(q_a_d, q9, v9, q_p_d, qd_p_d, qdd_p_d)
        if exact is not None:  # the rolls': the exact rolls' rates and accelerations
            qd_a_d[2:], qdd_a_d[2:] = exact[2:4], exact[4:6]
        if self._reference_derivative is not None:  # the pitch's, from the lateral loop's model
            qd_a_d[1], qdd_a_d[1] = self.pitch_derivatives(terms, q9, v9, f, b_lateral)
        u_a, f, tau = self.attitude_loop(terms, q9, v9, q_a_d, qd_a_d, qdd_a_d, f, b, F_inv)
        rotor_forces, predicted = self.allocate(terms, f, tau, F_known, self.settings.keep_torques)
        return ControlOutput(
            rotor_forces=rotor_forces,
            thrusts=f,
            torques=tau,
            attitude_desired=q_a_d,
            attitude_rate_desired=qd_a_d,
            attitude_acceleration_desired=qdd_a_d,
            u_p=u_p,
            u_a=u_a,
            chain_forces=f_u,
            com=np.array([terms.x_G, terms.vx_G]),
            predicted_acceleration=predicted,
            contact_force=F_seen,
        )

    # -- the stages of one tick (unchecked; called by step) ------------------
    def chain_loop(self, terms, q9, v9, q_p_d, qd_p_d, qdd_p_d, b=None, F=None):
        """Eq. (21), (22), (25): (u_p (4,), f_u (4,), thrusts f (2,), desired rolls (2,))."""
        u_p = self.chain_feedback(q9, v9, q_p_d, qd_p_d, qdd_p_d)
        return (u_p, *self.chain_forces(terms, q9, u_p, b, F))

    def chain_feedback(self, q9, v9, q_p_d, qd_p_d, qdd_p_d):
        """Eq. (21): the auxiliary input u_p (4,) of the chain."""
        e_p = q9[self._q_p] - q_p_d
        ed_p = v9[self._q_p] - qd_p_d
        return qdd_p_d - self._kp_p * e_p - self._kd_p * ed_p  # eq. (21)

    def chain_forces(self, terms, q9, u_p, b=None, F=None):
        """Eq. (22), (25): f_u (4,), thrusts f (2,) and desired rolls (2,) giving the chain
        ``u_p``; ``F`` (3,) a known force (N, world) of the environment on the tool."""
        asked = u_p if b is None else u_p - b[self._q_p]  # the model's share of u_p
        if self._crossing is not None:  # near a planned crossing: eq. (7) damped, :mod:`.crossing`
            f_u = damped_chain_forces(terms, asked, self._crossing, F, self._drone_mass)
        else:
            f_u = terms.M_t @ asked + terms.c_t  # eq. (22), lower line
            if not np.all(np.isfinite(f_u)):
                raise SingularityError(
                    f"the links are aligned (|sin q21| = {abs(np.sin(q9[6])):.2e}): eq. (7) "
                    "is inverted there only along a planned crossing (docs/reconfiguration.md)"
                )
            if F is not None:  # eq. (7) with the tool's force: f_p = J_p⁻ᵀ (M_p q̈_p + c_p − Q_F)
                f_u = f_u - terms.solve_J_pT(np.array([F[1], F[2], 0.0, 0.0]))
        rolls = q9[self._rolls]
        f = -np.sin(rolls) * f_u[self._fy] + np.cos(rolls) * f_u[self._fz]  # eq. (22)
        u_phi = np.arctan2(-f_u[self._fy], f_u[self._fz])  # eq. (25), corrected
        if self._roll_rates is not None:  # the roll condition |f_u| sin(φ − α) = m_d d φ̇²
            ratio = self._drone_mass * self._offsets * self._roll_rates**2
            ratio /= np.hypot(f_u[self._fy], f_u[self._fz])
            u_phi = u_phi + np.arcsin(np.clip(ratio, -1.0, 1.0))
        return f_u, f, u_phi

    # -- force/position control ---------------------------------------------
    def interaction(self, terms, q9, v9, u_tool, b, F_measured, contact: ContactReference):
        """Force/position control along ``contact.normal`` at one tick.

        Returns ``(b, F_seen, F_inv, u_tool)``: the disturbance estimate left to
        cancel; the environment's force on the tool as measured, or estimated from
        ``b`` (3,); the force the inversion balances (3,): the one seen along the
        wall, the one wanted across it; and the tool's (y, z) acceleration (2,),
        the position loop's along the wall, the force loop's across it.

        The tare is the normal part of ``Λ b_tool`` that is the model's own error, not
        the wall's (the robot heavier than its model, on a ceiling): that of ``b``
        low-passed over ``InteractionSettings.tare_time``, followed until the touch and
        held from it. It is cancelled; the rest of the normal part is left to the force
        loop. Without a measured force, that rest is the normal force, and the friction is
        left in ``b``, cancelled with the estimate's lag (docs/control.md: on a wall with
        friction the slide then oscillates).
        """
        s = self.settings.interaction
        n = contact.normal
        n_yz = n[1:]
        # the normal part of the tool's unexplained force, Λ b_tool
        unexplained = np.zeros(3) if b is None else self.unexplained_tool_force(b, terms)
        unexplained = (unexplained @ n) * n
        # the model's own error along n (the tare): b low-passed, followed while the tool
        # flies free and held from the touch on; the rest is what the wall adds
        if contact.touch is None or self._tare is None:
            slow = self._slow_b
            tare = np.zeros(3) if slow is None else self.unexplained_tool_force(slow, terms)
            self._tare = (tare @ n) * n
        unexplained = unexplained - self._tare
        F_seen = unexplained if F_measured is None else F_measured
        if b is not None:  # b's normal part at the tool beyond the tare: regulated by the
            E_F = np.zeros(9)  # force loop, not cancelled (the tare is)
            E_F[:3] = unexplained
            b = b - terms.solve_M(E_F)
        speed = float(v9[1:3] @ n_yz)  # of the tool towards the wall (m/s)
        along = u_tool - (u_tool @ n_yz) * n_yz
        error = contact.force_desired + float(F_seen @ n)  # F_d − the normal force
        u_normal = -s.normal_damping * (speed - contact.approach_speed - s.admittance * error)
        if contact.touch is None:  # before the touch: move in, push nothing
            self._in_contact = False
            push = 0.0
        elif s.mode == "force":
            if not self._in_contact:  # the touch: start the integral afresh
                self._in_contact = True
                self._force_integral = 0.0
            if contact.force_steady:  # while F_d ramps the force lags it: no windup
                integral = self._force_integral + s.force_integral * error * self.settings.dt
                self._force_integral = min(s.integral_limit, max(-s.integral_limit, integral))
            push = contact.force_desired + s.force_gain * error + self._force_integral
        else:  # impedance about a set point F_d / K behind the touch
            self._in_contact = True
            depth = float((q9[:3] - contact.touch) @ n)
            push = contact.force_desired - s.impedance_stiffness * depth
            push -= s.impedance_damping * speed
            u_normal = 0.0
        F_inv = F_seen - (F_seen @ n) * n - push * n
        return b, F_seen, F_inv, along + u_normal * n_yz

    def _low_pass(self, b: np.ndarray) -> None:
        """Fold ``b`` (9,) into its low-pass over ``tare_time`` (a first order, sampled at dt)."""
        if self._tare_weight == 0.0:
            self._slow_b = None
        elif self._slow_b is None:
            self._slow_b = b.copy()
        else:
            self._slow_b += self._tare_weight * (b - self._slow_b)

    def unexplained_tool_force(self, b: np.ndarray, terms=None) -> np.ndarray:
        """Λ b_tool (3,) (N): the force at the tool that would explain ``b``'s tool part,
        with Λ = ((M⁻¹)_tool)⁻¹ the tool's apparent inertia (at the last tick's state
        unless ``terms`` are given)."""
        terms = self._terms if terms is None else terms
        M_inv_tool = terms.solve_M(self._E_tool)[:3]
        return np.linalg.solve(M_inv_tool, b[:3])

    def lateral_loop(self, terms, q9, f, b=None) -> float:
        """Eq. (19)-(20), corrected (m_t multiplies): the desired pitch u_θ (rad); with the
        disturbance estimate ``b`` (9,), less the CoM's unexplained x acceleration."""
        vertical = np.cos(q9[self._rolls]) @ f
        x_G = terms.x_G
        b_x = 0.0
        if b is not None:  # the unexplained x force on the whole robot is (M b)_x (q9's x
            # moves every body): the CoM's unexplained acceleration b_x, cancelled; the
            # pitch that cancels it leaves the tool h_G sin θ_b behind the CoM: aim the CoM
            # there, so that the tool stays at x = 0
            b_x = float(terms.M[0] @ b) / self._total_mass
            x_G -= terms.h_G * np.sin(-self._total_mass * b_x / vertical)
        u_x = -self._kp_x * x_G - self._kd_x * terms.vx_G - b_x  # eq. (19)
        return self._total_mass * u_x / vertical

    def pitch_derivatives(self, terms, q9, v9, f, b=None) -> tuple[float, float]:
        """d/dt and d²/dt² (rad/s, rad/s²) of the lateral loop's pitch u_θ = m_t u_x / V
        (eq. 20, V the thrusts' vertical sum, held), from the model of the CoM's motion:
        ẍ_G = V sin θ / m_t (+ b_x, the unexplained part, when the loop cancels it) and
        x⃛_G = V cos θ θ̇ / m_t. Fed forward, they let the pitch follow u_θ whatever the
        lateral loop's bandwidth (the filtered derivatives lag it by the filter)."""
        vertical = np.cos(q9[self._rolls]) @ f
        m = self._total_mass
        b_x = 0.0 if b is None else float(terms.M[0] @ b) / m
        theta, theta_rate = q9[4], v9[4]
        a_G = vertical * np.sin(theta) / m + b_x
        j_G = vertical * np.cos(theta) * theta_rate / m
        du_x = -self._kp_x * terms.vx_G - self._kd_x * a_G  # d/dt of eq. (19)
        ddu_x = -self._kp_x * a_G - self._kd_x * j_G
        return m * du_x / vertical, m * ddu_x / vertical

    def attitude_filters(self, q_a_d, q9=None, v9=None, q_p_d=None, qd_p_d=None, qdd_p_d=None):
        """Filtered first and second time derivatives (4,) of q_a^d (§5.1), or of the
        reference's attitude (:meth:`reference_attitude`) with ``attitude_feedforward =
        "reference"`` (the state and the chain's reference are then needed)."""
        derivative, signal = self._attitude_derivative, q_a_d
        if self._reference_derivative is not None:
            derivative = self._reference_derivative
            signal = self.reference_attitude(q9, v9, q_p_d, qd_p_d, qdd_p_d)
        if not self._started:
            derivative.reset(signal)
            self._started = True
        return derivative(signal)

    def reference_attitude(self, q9, v9, q_p_d, qd_p_d, qdd_p_d) -> np.ndarray:
        """q_a (4,) the reference alone asks for: [0, 0, u_φ1, u_φ2] with the rolls of
        eq. (25) for ``f_u = M_t q̈_p^d + c_t`` (eq. 22) at the desired chain (q_p^d,
        q̇_p^d), the drones' rolls as measured."""
        q, v = q9.copy(), v9.copy()
        q[self._q_p], v[self._q_p] = q_p_d, qd_p_d
        M_t, c_t = passive_chain_terms(self.robot, q, v)
        f_u = M_t @ qdd_p_d + c_t  # eq. (22), the reference's share
        u_phi = np.arctan2(-f_u[self._fy], f_u[self._fz])  # eq. (25), corrected
        return np.array([0.0, 0.0, u_phi[0], u_phi[1]])

    def attitude_loop(self, terms, q9, v9, q_a_d, qd_a_d, qdd_a_d, f, b=None, F=None):
        """Eq. (27), (29), (28): (u_a (4,), thrusts f (2,), torques τ (6,)); ``F`` (3,) a
        known force (N, world) of the environment on the tool."""
        e_a = q9[self._q_a] - q_a_d
        ed_a = v9[self._q_a] - qd_a_d
        u_a = qdd_a_d - self._kp_a * e_a - self._kd_a * ed_a  # eq. (27)
        asked = u_a if b is None else u_a - b[self._q_a]  # the model's share of u_a
        if self.settings.perturbation_compensation:  # eq. (29), the rolls the model is asked for
            f = f + self._drone_mass * self._offsets * asked[2:]
        generalized = terms.c - terms.J_f.T @ f
        if F is not None:
            generalized[:3] -= F
        rhs = asked + terms.M_inv_a @ generalized
        return u_a, f, terms.A_tau_pinv @ rhs  # eq. (28), minimum-norm

    def allocate(self, terms, f, tau, F=None, keep_torques=False):
        """Rotor forces (8,) of (f, τ) by the mixer's inverse, and the model's q̈9 (9,)
        under those forces clipped to the limits (eq. 15) and the known tool force ``F``
        (3,), for the state estimator. With ``keep_torques`` a drone beyond its rotor
        limits gives up thrust, not torque (:meth:`Mixer.keep_torques`)."""
        rotor_forces = self.mixer.rotor_forces(f, tau)
        if self.rotor_lag is not None:  # lead the lag: the rotors reach the needed forces
            rotor_forces = self.rotor_lag.command(rotor_forces, self.mixer)
        if self.settings.yaw_gives_way:
            rotor_forces = self.mixer.yaw_gives_way(rotor_forces)
        if keep_torques:
            rotor_forces = self.mixer.keep_torques(rotor_forces)
        self._tool_force = F
        return rotor_forces, self._prediction(terms, rotor_forces, F)

    def predict(self, rotor_forces: ArrayLike) -> np.ndarray:
        """The model's q̈9 (9,) at the last tick's state under ``rotor_forces`` (8,) (N),
        clipped to the limits, and the tool force measured then: the state estimator's
        prediction when the robot flies other rotor forces than the cascade's."""
        rotor_forces = as_vector(rotor_forces, 8, "rotor_forces")
        return self._prediction(self._terms, rotor_forces, self._tool_force)

    def _prediction(self, terms, rotor_forces, F):
        if self.rotor_lag is not None:  # what the lagging rotors give over the period
            rotor_forces = self.rotor_lag.applied(self.mixer.clip(rotor_forces)[0])
        return model_acceleration(terms, self.mixer, rotor_forces, F)


class RotorLagModel:
    """The controller's model of its rotors' first-order lag ``T ḟ = f_cmd − f``.

    It keeps the forces ``f̂`` (8,) the rotors have, as the lag says, at the start of
    each control period. With the command held over the period, the lag is solved
    exactly (as the plant's :class:`~flypar.world.disturbances.RotorLag`): the forces
    end it at ``c + (f̂ − c) a`` with ``a = exp(−dt/T)`` and average ``c + (f̂ − c) w``
    with ``w = T (1 − a)/dt``. :meth:`command` leads the needed forces ``f_n``: it asks
    ``c = f̂ + k (f_n − f̂)`` with ``k = (1 − a_r)/(1 − a)``, ``a_r = exp(−dt/τ_r)``, so
    that the modelled forces reach ``f_n`` with the time constant τ_r instead of T.
    Fed the commands clipped to the rotor limits, ``f̂`` stays within them: a command
    against a limit never winds anything up.
    """

    def __init__(self, time_constant: float, response_time: float, dt: float) -> None:
        exact = RotorLag(time_constant, dt)  # the plant's lag: the same exact solution
        self.time_constant = exact.time_constant
        self.decay, self.mean_weight = exact.decay, exact.mean_weight
        response = np.exp(-dt / response_time) if response_time > 0.0 else 0.0
        self.lead = max(1.0, (1.0 - response) / (1.0 - self.decay))
        """k, the lead's gain (1: no lead)."""
        self.forces: np.ndarray | None = None
        """(8,) f̂, the modelled rotor forces at the start of this period (N)."""
        self._next: np.ndarray | None = None

    @classmethod
    def of(cls, time_constant: float, settings: ControllerSettings) -> RotorLagModel | None:
        """The lag model of a robot whose rotors lag by ``time_constant`` (s), or None."""
        if time_constant <= 0.0:
            return None
        return cls(time_constant, settings.rotor_response_time, settings.dt)

    def reset(self) -> None:
        """Forget the forces (the next command starts them, as the plant's lag starts)."""
        self.forces, self._next = None, None

    def command(self, needed: np.ndarray, mixer: Mixer) -> np.ndarray:
        """The command (8,) (N) that leads ``needed`` (8,); starts a new period."""
        if self._next is not None:
            self.forces = self._next
        if self.forces is None:  # the rotors spin at the first command when the run starts
            self.forces = mixer.clip(needed)[0]
        return self.forces + self.lead * (needed - self.forces)

    def applied(self, clipped: np.ndarray) -> np.ndarray:
        """The mean force (8,) over this period under the ``clipped`` command (8,); the
        forces the period ends at are kept for the next."""
        start = clipped if self.forces is None else self.forces
        self._next = clipped + (start - clipped) * self.decay
        return clipped + (start - clipped) * self.mean_weight
