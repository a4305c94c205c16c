"""A trajectory refused at a wall."""

from __future__ import annotations

import re

import pytest

import flypar
from flypar.contact import Wall


def test_a_trajectory_error_gives_the_time_once():
    start = flypar.default_configuration()[list(flypar.Q_P)]
    up = flypar.Trajectory([start, start + [0.0, 0.4, 0.0, 0.0]], [2.0], start=1.0)
    roof = Wall(point=(0.0, 0.0, 2.3), normal=(0.0, 0.0, -1.0))  # a ceiling at 2.3 m
    with pytest.raises(flypar.TrajectoryError) as info:
        flypar.simulate("stabilise", trajectory=up, environment=[roof])
    text = str(info.value)
    assert text.startswith(f"t = {info.value.time:.3f} s: drone 1 (its rotor disc) would enter")
    assert len(re.findall(r"\bt = ", text)) == 1 and " s: " in text
