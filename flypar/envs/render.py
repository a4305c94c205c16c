"""Frames of an episode: the robot in the y–z plane, drawn by matplotlib's Agg (no display)."""

from __future__ import annotations

import numpy as np

#: Size (pixels) of a rendered frame: (height, width).
FRAME_SIZE = (360, 480)


class Frames:
    """The figure of one episode's frames: a fixed view around the start, the walls drawn.

    Parameters
    ----------
    robot : Robot
        The plant's robot (what is drawn).
    start_q9 : (9,) the start pose (m, rad): the view is centred on it.
    walls : the episode's walls.
    title : the frames' title, before the time.
    """

    def __init__(self, robot, start_q9: np.ndarray, walls, title: str) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from ..viz.plots import draw_wall

        height, width = FRAME_SIZE
        figure = Figure(figsize=(width / 100, height / 100), dpi=100)
        figure.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.9)
        self.canvas, self.robot, self.title = FigureCanvasAgg(figure), robot, title
        self.axes = figure.add_subplot()
        self.view = (start_q9[1] - 1.0, start_q9[1] + 1.0), (start_q9[2] - 0.5, start_q9[2] + 1.0)
        for wall in walls:
            draw_wall(self.axes, wall, *self.view)
        self.axes.grid(True, alpha=0.3)
        self.drawn: list = []

    def frame(self, q9: np.ndarray, desired: np.ndarray, t: float) -> np.ndarray:
        """The frame (360, 480, 3) uint8 of the robot at ``q9`` (9,), the desired tool
        position ``desired`` (y, z) (a red cross) and the time ``t`` (s) in the title."""
        from ..viz.plots import draw_chain

        ax = self.axes
        for artist in self.drawn:  # the last frame's robot and target
            artist.remove()
        before = (len(ax.lines), len(ax.patches), len(ax.texts))
        draw_chain(ax, self.robot, q9)
        ax.plot(desired[0], desired[1], "x", color="tab:red", ms=8, mew=2, zorder=4)
        self.drawn = [*ax.lines[before[0] :], *ax.patches[before[1] :], *ax.texts[before[2] :]]
        ax.set_xlim(*self.view[0])
        ax.set_ylim(*self.view[1])
        ax.set_title(f"{self.title}, t = {t:.3f} s")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


__all__ = ["FRAME_SIZE", "Frames"]
