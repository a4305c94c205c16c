"""Meshcat views of the robot (optional): the URDF's visuals, served on loopback.

``meshcat`` starts a local server (ZeroMQ and a web page on 127.0.0.1); open
the printed address in a browser to look. Nothing here is needed to simulate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..robot.model import load_visual_model

if TYPE_CHECKING:
    import pinocchio.visualize

    from ..robot.robot import Robot


def meshcat_visualizer(robot: Robot, viewer=None) -> pinocchio.visualize.MeshcatVisualizer:
    """A Pinocchio Meshcat visualiser of ``robot`` with its model loaded.

    Parameters
    ----------
    viewer : meshcat.Visualizer, optional
        An existing viewer; by default a new local server is started (loopback).
    """
    import meshcat
    from pinocchio.visualize import MeshcatVisualizer

    visual = load_visual_model(robot)
    vis = MeshcatVisualizer(robot.model, visual.copy(), visual)
    if viewer is None:
        viewer = meshcat.Visualizer(zmq_url=None)  # starts a server on 127.0.0.1
    vis.initViewer(viewer=viewer, open=False)
    vis.loadViewerModel(rootNodeName="flying_parallel_robot")
    return vis


def show_pose(robot: Robot, q9: ArrayLike, vis=None) -> pinocchio.visualize.MeshcatVisualizer:
    """Show ``robot`` at the paper coordinates ``q9`` (9,) in Meshcat; return the visualiser."""
    vis = meshcat_visualizer(robot) if vis is None else vis
    vis.display(robot.to_pinocchio(q9))
    return vis


def replay(
    robot: Robot, t: ArrayLike, q9: ArrayLike, vis=None, speed: float = 1.0, fps: float = 30.0
) -> pinocchio.visualize.MeshcatVisualizer:
    """Play a run back in Meshcat: ``t`` (N,) in s and ``q9`` (N, 9), at ``speed`` × real time."""
    import time

    vis = meshcat_visualizer(robot) if vis is None else vis
    t = np.asarray(t, dtype=float)
    q9 = np.asarray(q9, dtype=float)
    frames = np.arange(t[0], t[-1], speed / fps)
    for k in np.searchsorted(t, frames):
        vis.display(robot.to_pinocchio(q9[min(k, len(t) - 1)]))
        time.sleep(1.0 / fps)
    return vis
