"""A run as a Meshcat animation: a self-contained page (``replay.html``) or a live server.

The scene is built with Pinocchio's Meshcat visualiser on a meshcat window that
records its commands instead of sending them to a server: the robot with its URDF
visuals (the hector drone meshes, embedded), the desired path and the tool's trail,
one arrow per drone scaled by its thrust, and the run's walls; the robot and the
arrows move in a Meshcat animation at :data:`FPS` frames per second of simulated
time. :func:`replay_html` packs those commands and Meshcat's viewer script into one
HTML page that opens from disk in any browser, with no server and no network (the
page's own controls play, pause and scrub the animation); :func:`serve` sends them
to a live Meshcat server instead.

Meshcat's camera looks at the world's origin from (3, 0, 1) m; the robot flies 1.5–2.5 m
up, so the scene is shifted to put the middle of the run's motion at the origin, and
the camera is placed to frame all of it.
"""

from __future__ import annotations

import base64
import json
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: Animation frames per second of simulated time.
FPS = 30
#: Length (m) of a drone's thrust arrow per newton.
ARROW_SCALE = 0.02
#: Root of everything the page draws (shifted to frame the run).
ROOT = "/meshcat"


class _Recorder:
    """A meshcat window that keeps the last command of each kind for each path."""

    def __init__(self) -> None:
        self.commands: OrderedDict[tuple[str, str], dict] = OrderedDict()

    def send(self, command) -> None:
        data = command.lower()
        key = (data["type"], data["path"])
        if data["type"] == "set_property":
            key = (*key, data["property"])
        if data["type"] == "set_object":  # a new object: its old properties go
            for old in [k for k in self.commands if k[0] == "set_property" and k[1] == key[1]]:
                del self.commands[old]
        self.commands.pop(key, None)
        self.commands[key] = data

    def ordered(self) -> list[dict]:
        """Objects first, then properties and transforms, the animation last."""
        rank = {"set_object": 0, "set_property": 1, "set_transform": 2, "set_animation": 3}
        return sorted(self.commands.values(), key=lambda c: rank.get(c["type"], 4))


def _line(points: np.ndarray, color: int, width: float = 2.0):
    import meshcat.geometry as g

    return g.Line(
        g.PointsGeometry(np.ascontiguousarray(points.T, dtype=np.float32)),
        g.LineBasicMaterial(color=color, linewidth=width),
    )


def _frame_rows(t: np.ndarray, fps: float) -> np.ndarray:
    times = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    return np.minimum(np.searchsorted(t, times - 1e-9), len(t) - 1)


def record(result, robot=None, fps: float = FPS) -> list[dict]:
    """The Meshcat commands (lowered, in order) that draw and animate ``result``."""
    import meshcat
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from meshcat.animation import Animation

    from ..robot.kinematics import joint_positions
    from ..robot.robot import load_robot
    from .meshcat import meshcat_visualizer

    robot = robot or load_robot(result.params)
    window = _Recorder()
    viewer = meshcat.Visualizer(window=window)
    scene = viewer[ROOT]
    vis = meshcat_visualizer(robot, viewer=scene)
    # the paths: desired (red, dashed by nature of the samples) and obtained (the trail)
    desired = np.column_stack([np.zeros(len(result.t)), result.q_p_desired[:, :2]])
    scene["desired_path"].set_object(_line(desired[::10], 0xD62728))
    scene["tool_trail"].set_object(_line(result.q[::10, :3], 0x222222))
    # the walls: the solid behind each face, 0.4 m deep (a block from the ground to its top)
    for k, wall in enumerate(result.options.environment):
        n = np.asarray(wall.normal)
        depth = 0.4
        if abs(n[2]) > 0.99:  # a floor or a ceiling
            box, T = g.Box([3.0, 3.0, depth]), np.eye(4)
            T[:3, 3] = np.asarray(wall.point, float) - 0.5 * depth * n
        else:  # a vertical face: the box's y axis along the normal
            height = wall.top if wall.top is not None else 3.0
            box = g.Box([3.0, depth, height])
            T = tf.rotation_matrix(np.arctan2(-n[0], n[1]), [0, 0, 1])
            centre = np.asarray(wall.point, float) - 0.5 * depth * n
            centre[2] = 0.5 * height
            T[:3, 3] = centre
        scene[f"walls/{k}"].set_object(box, g.MeshLambertMaterial(color=0x9E9E9E, opacity=0.7))
        scene[f"walls/{k}"].set_transform(T)
    # one arrow per drone: a unit cylinder along its body z, scaled by the thrust
    for i in (1, 2):
        scene[f"thrust/{i}"].set_object(
            g.Cylinder(1.0, 0.008), g.MeshLambertMaterial(color=0x1F77B4)
        )
    animation = Animation(default_framerate=fps)
    rotate = tf.rotation_matrix(np.pi / 2, [1, 0, 0])  # meshcat's cylinder is along its y
    for frame, row in enumerate(_frame_rows(result.t, fps)):
        q9 = result.q[row]
        with animation.at_frame(scene, frame) as f:
            vis.viewer = f
            vis.display(robot.to_pinocchio(q9))
            positions = joint_positions(robot, q9)
            for i, roll, thrust in (
                (1, q9[7], result.thrusts[row, 0]),
                (2, q9[8], result.thrusts[row, 1]),
            ):
                length = max(float(thrust) * ARROW_SCALE, 1e-3)
                axis_z = np.array([0.0, -np.sin(roll), np.cos(roll)])
                base = positions[f"G{i}"]
                T = tf.rotation_matrix(roll, [1, 0, 0]) @ rotate
                T[:3, 3] = base + 0.5 * length * axis_z
                f[f"thrust/{i}"].set_transform(T)
                f[f"thrust/{i}"].set_property("scale", "vector3", [1.0, length, 1.0])
    vis.viewer = scene
    viewer.set_animation(animation, play=True, repetitions=1)
    viewer["/Axes"].set_property("visible", False)
    _frame_camera(viewer, result)
    return window.ordered()


def _frame_camera(viewer, result) -> None:
    """Shift the scene so the run's middle is at the origin; put the camera where it sees it."""
    import meshcat.transformations as tf

    points = np.vstack([result.q[:, :3], result.q[:, :3] + [0.0, 0.0, 0.8]])
    low, high = points.min(axis=0) - 0.6, points.max(axis=0) + 0.6
    centre = 0.5 * (low + high)
    span = float(np.max(high - low))
    viewer[ROOT].set_transform(tf.translation_matrix(-centre))
    viewer["/Grid"].set_transform(tf.translation_matrix([0.0, 0.0, -centre[2]]))
    distance = max(1.2 * span, 2.0)  # the default camera's 75° field of view
    # the camera's frame is rotated by +90° about x: its (x, y, z) is the world's (x, z, −y)
    viewer["/Cameras/default/rotated/<object>"].set_property(
        "position", [distance, 0.25 * distance, 0.0]
    )


@dataclass
class _Options:
    environment: tuple = ()


@dataclass
class RunLog:
    """What a replay needs of a run, read back from its folder by :func:`load_run`."""

    t: np.ndarray
    q: np.ndarray
    q_p_desired: np.ndarray
    thrusts: np.ndarray
    params: object
    options: _Options = field(default_factory=_Options)


def load_run(folder, params=None) -> RunLog:
    """The run written to ``folder`` (its ``log.npz`` and ``summary.json``).

    The robot's parameters and walls are those the summary records; ``params`` (a
    :class:`~flypar.RobotParams`) overrides them. Raises :class:`InputError` for a
    folder without a log, or a log without the columns a replay needs.
    """
    from ..robot.params import RobotParams
    from ..world.contact import Wall

    folder = Path(folder)
    log_path = folder / "log.npz"
    if not folder.is_dir():
        raise InputError(f"{folder} is not a folder: give the --out folder of a run")
    if not log_path.is_file():
        raise InputError(f"{folder} holds no run: there is no {log_path.name} in it")
    try:
        log = np.load(log_path)  # arrays only: a pickled object is refused
        arrays = {name: log[name] for name in ("t", "q", "q_p_desired", "thrusts")}
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(
            f"{log_path} is not a flypar run log (it does not read as one: "
            f"{type(exc).__name__}); run the simulation again to rewrite it"
        ) from exc
    summary = {}
    summary_path = folder / "summary.json"
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:
            raise InputError(f"{summary_path} is not a run's summary (not JSON: {exc})") from exc
    if params is None:
        recorded = summary.get("params")
        params = RobotParams(**_tuples(recorded)) if recorded else RobotParams()
    walls = tuple(Wall(**w) for w in summary.get("environment", []))
    return RunLog(**arrays, params=params, options=_Options(walls))


def _tuples(values: dict) -> dict:
    return {k: tuple(map(tuple, v)) if k == "drone_inertia" else v for k, v in values.items()}


def replay_html(result, robot=None, fps: float = FPS) -> str:
    """A self-contained HTML page (str) that plays ``result`` (no server, no network)."""
    return html_page(record(result, robot, fps))


def html_page(commands: list[dict]) -> str:
    """The Meshcat viewer with its script inlined, running ``commands`` (lowered) on load."""
    import umsgpack
    from meshcat.servers.zmqserver import VIEWER_ROOT

    script = (Path(VIEWER_ROOT) / "main.min.js").read_text()
    blobs = [base64.b64encode(umsgpack.packb(command)).decode("ascii") for command in commands]
    return _PAGE.format(script=script, commands=",\n".join(f'"{b}"' for b in blobs))


def write_replay(result, path, robot=None, fps: float = FPS) -> Path:
    """Write :func:`replay_html` of ``result`` to ``path``; return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(replay_html(result, robot, fps), encoding="utf-8")
    return path


def serve(result, robot=None, fps: float = FPS, viewer=None):
    """Send the animation to a live Meshcat server (a new one on loopback by default)."""
    import meshcat
    import umsgpack

    viewer = viewer or meshcat.Visualizer()
    socket = viewer.window.zmq_socket
    for command in record(result, robot, fps):
        socket.send_multipart(
            [command["type"].encode(), command["path"].encode(), umsgpack.packb(command)]
        )
        socket.recv()
    return viewer


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>flypar replay</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [
{commands}
];
for (const blob of commands) {{
    const bytes = Uint8Array.from(atob(blob), c => c.charCodeAt(0));
    viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""

__all__ = [
    "FPS",
    "RunLog",
    "html_page",
    "load_run",
    "record",
    "replay_html",
    "serve",
    "write_replay",
]
