"""The paper's nine coordinates q9 (paper §2) and the chain's and attitudes' parts of them.

They are used by :mod:`flypar.robot.model`, :mod:`flypar.robot.kinematics` and
:mod:`flypar.robot.dynamics`, which import them from here (and not from each other).
"""

from __future__ import annotations

#: Names of the nine paper coordinates, in order (m for x, y, z; rad for the rest).
COORDINATES = ("x", "y", "z", "psi", "theta", "phi", "q21", "phi1", "phi2")
#: Index of each paper coordinate in q9.
X, Y, Z, PSI, THETA, PHI, Q21, PHI1, PHI2 = range(9)

#: Planar passive-chain coordinates q_p = [y, z, φ, q21] (indices into q9).
Q_P = (Y, Z, PHI, Q21)
#: Attitude coordinates q_a = [ψ, θ, φ1, φ2] (indices into q9).
Q_A = (PSI, THETA, PHI1, PHI2)
