"""The push scenario: reconfigure the chain, touch a wall, press, slide along it, back off.

The scene (:func:`push_wall`): a block whose face is the plane y = 0.5 m (normal
along −y) up to its top at z = 1.9 m. From the start pose (docs/model.md) link 1
leans towards the face and drone 1 sits 0.5 m beyond the tool, so the tool is not
the robot's point nearest the face. The plan (:class:`PushPlan`) therefore first
turns the chain to φ = 100°, q21 = 60° (link 1 nearly vertical, leaning 10° away
from the face, drone 1 above the block's top, link 2 and drone 2 leaning away)
while the tool flies to ``standoff`` in front of the face at the start height;
then:

approach
    the tool moves towards the face at ``approach_speed`` until the controller
    finds the contact from its measurements (:class:`PushTask`);
press
    from the touch, the desired normal force rises from 0 to ``force`` in
    ``ramp_time`` (:meth:`PushTask.force_at`);
slide
    holding it, the tool slides ``slide`` along the face (up, along z) in ``slide_time``;
hold
    it holds still for ``hold_time``;
back off
    the desired force falls back to zero in ``release_time`` (still in
    force/position control, so the drones unload smoothly), then, in position
    control again, the tool backs off ``back_off`` along the normal in
    ``back_off_time`` and holds for ``tail``.

The phases after the approach start when the contact is found, so their times
are those of the run (:attr:`PushTask.phases`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..validation import check_non_negative, check_positive
from ..world.contact import Wall
from .trajectory import Trajectory, smooth_step

#: When the reconfiguration starts (s): after the stabilisation from level drones.
PUSH_START = 3.0
#: Normal force (N) above which the controller knows the tool touches (twice the
#: force sensor's noise half-width).
CONTACT_FORCE_THRESHOLD = 0.1
#: The same without a force sensor, for the force estimated from the disturbance
#: estimate (its noise: std 0.17 N, peaks of 0.7 N in free flight at noise 1e-3).
ESTIMATED_FORCE_THRESHOLD = 1.0
#: Distance (m) to the face within which the estimated tool position counts as a contact.
CONTACT_TOLERANCE = 1e-2
#: Speed (m/s) at which the tool moves in from there until it touches.
TOUCH_SPEED = 3e-3
#: How long (s) the tool may move in from the wall's being found before the run is refused
#: as contactless: twice what crossing :data:`CONTACT_TOLERANCE` at :data:`TOUCH_SPEED` takes.
TOUCH_TIME_LIMIT = 2.0 * CONTACT_TOLERANCE / TOUCH_SPEED


def push_wall(stiffness: float = 1000.0, damping: float = 10.0, friction: float = 0.3) -> Wall:
    """The push scenario's block: face y = 0.5 m, normal −y, top at z = 1.9 m."""
    return Wall(
        point=(0.0, 0.5, 0.0),
        normal=(0.0, -1.0, 0.0),
        stiffness=stiffness,
        damping=damping,
        friction=friction,
        top=1.9,
    )


#: The ceiling's height (m) of :func:`ceiling_wall`: the underside of a bridge deck.
CEILING_HEIGHT = 2.8


def ceiling_wall(
    height: float = CEILING_HEIGHT, stiffness: float = 1000.0, damping: float = 10.0,
    friction: float = 0.3,
) -> Wall:  # fmt: skip
    """A ceiling at ``height`` (m) over the robot, its face looking down (normal −z): the
    tool reaches it only from above the drones (docs/reconfiguration.md)."""
    return Wall(
        point=(0.0, 0.0, height),
        normal=(0.0, 0.0, -1.0),
        stiffness=stiffness,
        damping=damping,
        friction=friction,
    )


def faces_down(normal) -> bool:
    """Whether a face of unit outward ``normal`` (3,) looks down: a ceiling, which the tool
    pushes up on (a :class:`~flypar.world.contact.Wall`'s ``n``, or a summary's recorded
    ``normal``)."""
    return float(normal[2]) < -0.5


def ceiling_plan(force: float = 2.0) -> PushPlan:
    """The push on a ceiling: the chain flips to the other assembly mode (the mirror of the
    start pose, φ = −60°, q21 = 300°: the tool above the drones), climbs to the ceiling
    within ``reconfigure_time``, presses ``force`` (N) and slides 0.2 m along it."""
    return PushPlan(
        force=force, phi=math.radians(-60.0), q21=math.radians(300.0), reconfigure_time=12.0
    )


@dataclass(frozen=True)
class PushPlan:
    """The push scenario's motion and force profile (SI units, angles in rad)."""

    force: float = 2.0
    """Desired normal force during the slide (N), pushing into the wall."""
    phi: float = math.radians(100.0)
    """φ of the chain in contact (rad)."""
    q21: float = math.radians(60.0)
    """q21 of the chain in contact (rad)."""
    reconfigure_time: float = 4.0
    """Duration of the reconfiguration to the pose in front of the face (s)."""
    standoff: float = 0.02
    """Distance of the tool from the face at the end of the reconfiguration (m)."""
    approach_speed: float = 0.02
    """Speed of the approach (m/s)."""
    approach_limit: float = 0.05
    """How far beyond the face (m) the approach goes before the run is refused as contactless."""
    ramp_time: float = 1.0
    slide: float = 0.2
    """Length of the slide along the face (m)."""
    slide_time: float = 4.0
    hold_time: float = 1.0
    release_time: float = 0.5
    back_off: float = 0.05
    back_off_time: float = 1.0
    tail: float = 1.0
    start: float = PUSH_START

    def __post_init__(self) -> None:
        for f in (
            "force",
            "reconfigure_time",
            "standoff",
            "approach_speed",
            "approach_limit",
            "ramp_time",
            "slide_time",
            "hold_time",
            "release_time",
            "back_off",
            "back_off_time",
        ):
            check_positive(f, getattr(self, f))
        for f in ("slide", "tail", "start"):
            check_non_negative(f, getattr(self, f))

    def approach_time(self) -> float:
        """Nominal duration of the approach (s): the standoff at the approach speed."""
        return self.standoff / self.approach_speed

    def nominal_duration(self) -> float:
        """Length of the run (s) when the contact is found at the face."""
        return (
            self.start
            + self.reconfigure_time
            + self.approach_time()
            + self.ramp_time
            + self.slide_time
            + self.hold_time
            + self.release_time
            + self.back_off_time
            + self.tail
        )


@dataclass
class PushTask:
    """The push plan at run time: the reference of each tick, and the contact found.

    Parameters
    ----------
    plan : PushPlan
    wall : Wall
        The face to push on (its normal must lie in the robot's plane x = 0).
    start_q_p : (4,) the start pose's q_p.
    """

    plan: PushPlan
    wall: Wall
    start_q_p: np.ndarray
    force_sensor: bool = True
    """Whether the normal force comes from a force sensor (else: estimated; a higher
    threshold, and the touch also found by the estimated position reaching the face)."""
    reconfigure_with: object | None = None
    """How the chain gets from the start pose to the pose in front of the face: a function
    ``(start_q_p, pre_contact, start, duration) → trajectory`` (the ceiling push's flip:
    :func:`flypar.planning.crossing.flip_then`); ``None``: one rest-to-rest edge."""
    phases: dict = field(default_factory=dict)
    """Start time (s) of each phase reached: reconfigure, approach, press, slide, hold,
    back_off, end."""

    def __post_init__(self) -> None:
        n_out = self.wall.n
        if abs(n_out[0]) > 1e-9:
            raise ParameterError(
                "normal", self.wall.normal, "the wall pushed on must face the robot's plane x = 0"
            )
        p = self.plan
        self.n_in = -n_out  # the direction the tool pushes along (3,)
        self.tangent = np.array([0.0, -self.n_in[2], self.n_in[1]])  # along the face, in the plane
        start_tool = np.array([0.0, self.start_q_p[0], self.start_q_p[1]])
        self._check_face(start_tool)
        gap = -self.wall.penetration(start_tool)  # from the start along the normal to the face
        self.contact_point = start_tool + gap * self.n_in
        pre = self.contact_point - p.standoff * self.n_in
        self.pre_contact = np.array([pre[1], pre[2], p.phi, p.q21])
        if self.reconfigure_with is None:
            self.reconfigure = Trajectory(
                np.vstack([self.start_q_p, self.pre_contact]), [p.reconfigure_time], p.start
            )
        else:
            self.reconfigure = self.reconfigure_with(
                self.start_q_p, self.pre_contact, p.start, p.reconfigure_time
            )
        self.approach_start = p.start + p.reconfigure_time
        self.phases = {"reconfigure": p.start, "approach": self.approach_start}
        self.touch: np.ndarray | None = None
        """Where the tool first pushed above the threshold (3,) (m)."""
        self.found: float | None = None
        """When the wall was found (s): force/position control starts."""
        self.t_contact: float | None = None
        """When the tool touched (s): the press starts."""
        self._back_off_from: np.ndarray | None = None

    def _check_face(self, start_tool: np.ndarray) -> None:
        """Refuse a block with no face at the tool's height, or one the slide would leave.

        The tool approaches the face at its start height and slides ``plan.slide``
        along it; the whole slide must stay :data:`CONTACT_TOLERANCE` below the top.
        """
        top = self.wall.top
        if top is None:
            return
        z = float(start_tool[2])
        if z >= top - CONTACT_TOLERANCE:
            raise ParameterError(
                "top",
                top,
                f"no face to push at the tool's height z = {z:g} m (the block's top is {top:g} m)",
            )
        highest = z + max(0.0, self.plan.slide * self.tangent[2])
        if highest > top - CONTACT_TOLERANCE:
            raise ParameterError(
                "top",
                top,
                f"the slide leaves the face: it takes the tool from z = {z:g} m to "
                f"{highest:g} m, and the block's top is {top:g} m (the slide must end "
                f"{CONTACT_TOLERANCE * 1e3:g} mm below it); shorten PushPlan.slide to at most "
                f"{max(0.0, top - CONTACT_TOLERANCE - z):.3g} m, or give a taller block",
            )

    # -- planned poses (for the checks before the run) ----------------------
    def planned_poses(self, step: float = 0.01) -> list[tuple[float, np.ndarray, float]]:
        """(t, q_p (4,), normal force (N)) along the plan with the contact found at the face."""
        p = self.plan
        t_c = self.approach_start + p.approach_time()
        poses = []
        for t in np.arange(0.0, self.approach_start, step):
            poses.append((float(t), self.reconfigure(float(t))[0], 0.0))
        for t in np.arange(self.approach_start, t_c, step):
            q = self.pre_contact.copy()
            q[:2] += p.approach_speed * (t - self.approach_start) * self.n_in[1:]
            poses.append((float(t), q, 0.0))
        contact = np.array([*self.contact_point[1:], p.phi, p.q21])
        for t in np.arange(t_c, t_c + p.ramp_time + p.slide_time + p.hold_time, step):
            q, force = self._contact_reference(float(t), t_c, contact)[0], self.force_at(t, t_c)
            poses.append((float(t), q, force))
        back = t_c + p.ramp_time + p.slide_time + p.hold_time + p.release_time
        end = self._contact_reference(back, t_c, contact)[0]
        for t in np.arange(back, back + p.back_off_time + step, step):
            s = smooth_step((t - back) / p.back_off_time)[0]
            q = end.copy()
            q[:2] -= s * p.back_off * self.n_in[1:]
            poses.append((float(t), q, 0.0))
        return poses

    def force_at(self, t: float, t_contact: float) -> float:
        """The desired normal force (N) at ``t`` for a touch at ``t_contact``.

        The press's ramp ``F (1 − (1 − τ)³)``, τ = (t − t_contact) / ramp_time: it
        starts at its steepest (so the tool keeps pushing from the touch on, and
        does not bounce off a pad it reached slowly) and ends with zero rate and
        curvature (so it does not ring the pad when it reaches F).
        """
        p = self.plan
        tau = min(max((t - t_contact) / p.ramp_time, 0.0), 1.0)
        return p.force * (1.0 - (1.0 - tau) ** 3)

    def _contact_reference(self, t: float, t_contact: float, anchor_q_p: np.ndarray):
        p = self.plan
        slide_start = t_contact + p.ramp_time
        s, ds, dds = smooth_step((t - slide_start) / p.slide_time)
        q = anchor_q_p.copy()
        qd, qdd = np.zeros(4), np.zeros(4)
        q[:2] += p.slide * s * self.tangent[1:]
        if slide_start < t < slide_start + p.slide_time:
            qd[:2] = p.slide * ds / p.slide_time * self.tangent[1:]
            qdd[:2] = p.slide * dds / p.slide_time**2 * self.tangent[1:]
        return q, qd, qdd

    # -- the reference at run time -------------------------------------------
    def reference(self, t: float, q_estimated: np.ndarray, normal_force: float):
        """(q_p^d, q̇_p^d, q̈_p^d, desired force or None, touch point or None, approach
        speed) at tick ``t``.

        ``q_estimated`` (9,) is the controller's estimate and ``normal_force`` (N) the
        normal force it sees (measured, or estimated). The wall is found when that
        force exceeds :data:`CONTACT_FORCE_THRESHOLD` or the tool comes within
        :data:`CONTACT_TOLERANCE` of the face: force/position control starts (a
        desired force is returned) and the tool moves in at :data:`TOUCH_SPEED`.
        The touch is the first tick the force exceeds the threshold: the press's
        ramp starts, and the approach speed fades out with it.
        """
        p = self.plan
        if t < self.approach_start:
            return (*self.reconfigure(t), None, None, 0.0, False)
        tool = q_estimated[:3]
        threshold = CONTACT_FORCE_THRESHOLD if self.force_sensor else ESTIMATED_FORCE_THRESHOLD
        pressing = normal_force > threshold
        if not self.force_sensor:
            pressing = pressing or self.wall.penetration(tool) >= 0.0
        if self.found is None:  # approaching
            near = self.wall.penetration(tool) > -CONTACT_TOLERANCE
            if not (pressing or near):
                q = self.pre_contact.copy()
                q[:2] += p.approach_speed * (t - self.approach_start) * self.n_in[1:]
                qd = np.zeros(4)
                qd[:2] = p.approach_speed * self.n_in[1:]
                return q, qd, np.zeros(4), None, None, 0.0, False
            on_face = tool + self.wall.penetration(tool) * self.wall.n  # the face point nearest
            self._anchor_q_p = np.array([on_face[1], on_face[2], p.phi, p.q21])
            self.found = self.phases["found"] = t
        if self.touch is None:
            if not pressing:  # found, not touched yet: move in
                q = self._anchor_q_p
                return q.copy(), np.zeros(4), np.zeros(4), 0.0, None, TOUCH_SPEED, False
            self.touch = np.array([0.0, tool[1], tool[2]])
            t_c = self.t_contact = t
            self.phases.update(
                press=t_c,
                slide=t_c + p.ramp_time,
                hold=t_c + p.ramp_time + p.slide_time,
                back_off=t_c + p.ramp_time + p.slide_time + p.hold_time,
                withdraw=t_c + p.ramp_time + p.slide_time + p.hold_time + p.release_time,
                end=t_c
                + p.ramp_time
                + p.slide_time
                + p.hold_time
                + p.release_time
                + p.back_off_time,
            )
        if t < self.phases["withdraw"]:
            q, qd, qdd = self._contact_reference(t, self.t_contact, self._anchor_q_p)
            fading = 1.0 - float(smooth_step((t - self.t_contact) / p.ramp_time)[0])
            force = self.force_at(t, self.t_contact)
            if t >= self.phases["back_off"]:  # the release
                force *= 1.0 - float(smooth_step((t - self.phases["back_off"]) / p.release_time)[0])
            steady = self.phases["slide"] <= t < self.phases["back_off"]
            return q, qd, qdd, force, self.touch, TOUCH_SPEED * fading, steady
        if self._back_off_from is None:
            start = self._contact_reference(t, self.t_contact, self._anchor_q_p)[0]
            start[:2] = q_estimated[1:3]  # from where the tool is: no jump in the error
            self._back_off_from = start
        tau = (t - self.phases["withdraw"]) / p.back_off_time
        s, ds, dds = smooth_step(tau)
        direction = -self.n_in[1:] * p.back_off
        q, qd, qdd = self._back_off_from.copy(), np.zeros(4), np.zeros(4)
        q[:2] += s * direction
        if 0.0 < tau < 1.0:
            qd[:2] = ds / p.back_off_time * direction
            qdd[:2] = dds / p.back_off_time**2 * direction
        return q, qd, qdd, None, None, 0.0, False

    def finished(self, t: float) -> bool:
        """Whether the plan is over at ``t``: backed off, and held for ``tail``."""
        return "end" in self.phases and t >= self.phases["end"] + self.plan.tail - 1e-9

    def contact_missed(self, t: float) -> bool:
        """Whether the approach went ``approach_limit`` beyond the face without finding it,
        or the tool, the wall found, has not touched it within :data:`TOUCH_TIME_LIMIT`."""
        p = self.plan
        if self.touch is not None or t < self.approach_start:
            return False
        if self.found is not None:
            return t - self.found > TOUCH_TIME_LIMIT
        travelled = p.approach_speed * (t - self.approach_start)
        return travelled > p.standoff + p.approach_limit

    def missed_message(self) -> str:
        """What :meth:`contact_missed` found, in words."""
        return missed_message(self.plan.approach_limit, self.found)


def missed_message(approach_limit: float, found: float | None) -> str:
    """Why a push found no contact: ``found`` (s) is when the wall was found, or None."""
    if found is None:
        return f"no contact found {approach_limit:g} m beyond the wall's face"
    return (
        f"the wall was found at t = {found:.3f} s (the tool's estimate within "
        f"{CONTACT_TOLERANCE * 1e3:g} mm of its face), but no touch followed in the "
        f"{TOUCH_TIME_LIMIT:.3g} s after: the normal force the controller sees never passed "
        "the touch's threshold"
    )


__all__ = [
    "CONTACT_FORCE_THRESHOLD",
    "ESTIMATED_FORCE_THRESHOLD",
    "CONTACT_TOLERANCE",
    "CEILING_HEIGHT",
    "PUSH_START",
    "PushPlan",
    "ceiling_plan",
    "ceiling_wall",
    "faces_down",
    "PushTask",
    "push_wall",
]
