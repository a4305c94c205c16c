"""Compare the force/position control modes and the force sensing on the push scenario.

Direct force control (flypar's default) and impedance control, each with the force
sensor at the tool (default, ±0.05 N) and without it (the force the disturbance
estimate explains), on the push (noise ±1e-3, seed 0) in the cases named on the
command line (default: all of :data:`CASES`). Prints a Markdown table (the one of
docs/control.md) and writes bench/results/interaction_modes.json.

    python bench/interaction_modes.py [case ...]
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor

import flypar

try:
    from common import write
except ImportError:  # imported as bench.interaction_modes
    from .common import write

#: The cases: name → (label, simulate's keyword arguments).
CASES = {
    "default": ("the push (2 N, 1000 N/m, μ = 0.3)", {}),
    "stiff": ("a stiff wall, 5000 N/m", {"environment": [flypar.push_wall(stiffness=5000.0)]}),
    "heavy": ("the tool 20 % heavier", {"plant_params": flypar.RobotParams(effector_mass=0.6)}),
    "5N": ("5 N (96 % of the capability)", {"force": 5.0}),
    "smooth": ("a smooth wall, μ = 0", {"environment": [flypar.push_wall(friction=0.0)]}),
}
DESIGNS = {
    "force, sensor": {"mode": "force"},
    "impedance, sensor": {"mode": "impedance"},
    "force, estimated": {
        "mode": "force",
        "sensors": flypar.SensorSettings(force_sensor=False),
    },
}


def _run(job):
    case, design = job
    kwargs = CASES[case][1] | DESIGNS[design]
    row = {"case": case, "design": design}
    try:
        s = flypar.simulate("push", **kwargs).summary
    except flypar.DivergenceError as exc:
        return row | {"completed": False, "time_s": exc.time}
    return row | {
        "completed": True,
        "force_rms_N": s["normal_force_error_N"]["rms"],
        "force_max_N": s["normal_force_error_N"]["max"],
        "overshoot_N": s["force_overshoot_N"],
        "losses": s["contact_losses"]["count"],
        "along_rms_mm": s["tangential_error_mm"]["rms"],
        "x_rms_mm": s["lateral_x_mm"]["rms"],
        "rotors_N": s["rotor_force_range_after_20ms_N"],
    }


def main(names: list[str]) -> None:
    jobs = [(case, design) for case in names for design in DESIGNS]
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(_run, jobs))
    print(
        "force error RMS / max (N), touch overshoot (N), contact losses, error along the "
        "wall RMS (mm)\n"
    )
    print("| case | " + " | ".join(DESIGNS) + " |")
    print("| --- |" + " --- |" * len(DESIGNS))
    for case in names:
        cells = []
        for design in DESIGNS:
            r = next(r for r in rows if r["case"] == case and r["design"] == design)
            if not r["completed"]:
                cells.append(f"diverged at {r['time_s']:.1f} s")
                continue
            cells.append(
                f"{r['force_rms_N']:.3f} / {r['force_max_N']:.2f}, {r['overshoot_N']:.2f}, "
                f"{r['losses']}, {r['along_rms_mm']:.2f}"
            )
        print(f"| {CASES[case][0]} | " + " | ".join(cells) + " |")
    print(f"wrote {write('interaction_modes', {'rows': rows})}")


if __name__ == "__main__":
    main(sys.argv[1:] or list(CASES))
