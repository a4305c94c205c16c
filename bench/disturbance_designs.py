"""Compare two ways of making the cascade survive a plant that is not its model.

1. Disturbance estimation (flypar's default): the state estimator's third state b, the
   acceleration the model does not explain, cancelled in the dynamic inversion.
2. Integral action: the estimator without b, and PID instead of PD on the chain loop
   (q_p), its three poles at the loop's ωn (K_p = 3 ωn², K_d = 3 ωn, K_i = ωn³). (The
   same on the lateral loop, ωn = 2 rad/s, makes it oscillate against the pitch loop and
   diverge by 11 s on the nominal square: the lateral loop keeps its PD.)

Both on the square (t_e = 3 s, noise ±1e-3, seed 0) for the cases named on the
command line (default: nominal, tool_heavy, drones_heavy, offset_long, push, pickup).
Prints a Markdown table and writes bench/results/disturbance_designs.json.

    python bench/disturbance_designs.py [case ...]
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import flypar.sim
from flypar.control.cascade import CascadeController
from flypar.studies.robustness import CASES, run_case

try:
    from common import write
except ImportError:  # imported as bench.disturbance_designs
    from .common import write


class IntegralCascade(CascadeController):
    """The cascade with integral action on q_p (eq. 21), its three poles at ωn."""

    def __init__(self, robot, settings=None):
        super().__init__(robot, settings)
        g = self.settings.gains
        self._kp_p, self._kd_p, self._ki_p = 3 * g.chain**2, 3 * g.chain, g.chain**3
        self._integral_p = np.zeros(4)

    def chain_loop(self, terms, q9, v9, q_p_d, qd_p_d, qdd_p_d, b=None, F=None):
        self._integral_p += self.settings.dt * (q9[self._q_p] - q_p_d)
        return super().chain_loop(
            terms, q9, v9, q_p_d, qd_p_d, qdd_p_d - self._ki_p * self._integral_p, b, F
        )


def _run(job):
    name, design = job
    if design == "integral":
        flypar.sim.parts.CascadeController = IntegralCascade
        try:
            row = run_case(name, disturbance_observer=False, engine="python")  # a Python variant
        finally:
            flypar.sim.parts.CascadeController = CascadeController
    else:
        row = run_case(name, disturbance_observer=(design == "estimation"))
    row.pop("summary")
    return row | {"design": design}


def main(names: list[str]) -> None:
    designs = ("estimation", "integral", "none")
    jobs = [(name, design) for name in names for design in designs]
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(_run, jobs))
    print("| plant differs by | " + " | ".join(designs) + " |")
    print("| --- |" + " --- |" * len(designs))
    for name in names:
        cells = []
        for design in designs:
            row = next(r for r in rows if r["case"] == name and r["design"] == design)
            text = f"{row['rms_mm']:.3g} / {row['max_mm']:.3g}"
            cells.append(text if row["completed"] else f"diverged ({text})")
        print(f"| {CASES[name].label} | " + " | ".join(cells) + " |")
    print(f"wrote {write('disturbance_designs', {'rows': rows})}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["nominal", "tool_heavy", "drones_heavy", "offset_long", "push", "pickup"])
