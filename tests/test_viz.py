"""The model loads into Pinocchio's Meshcat visualiser without a browser."""

from __future__ import annotations

import pytest

from flypar import default_configuration


def test_meshcat_loads_the_model(robot):
    meshcat = pytest.importorskip("meshcat")
    try:
        viewer = meshcat.Visualizer(zmq_url=None)
    except Exception as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"no Meshcat server could start on loopback: {exc}")
    from flypar.viz.meshcat import meshcat_visualizer, show_pose

    vis = meshcat_visualizer(robot, viewer=viewer)
    assert "127.0.0.1" in viewer.url()
    assert len(vis.visual_model.geometryObjects) == 5
    show_pose(robot, default_configuration(), vis=vis)
