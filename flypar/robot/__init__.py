"""What the robot is: its parameters, its URDF and MJCF, its Pinocchio model and its mechanics.

``params`` (RobotParams) → ``urdf`` / ``mjcf`` (the files) → ``model`` (Pinocchio, the
loop constraint, q9 ↔ Pinocchio's state; :class:`~flypar.robot.model.Robot`) →
``kinematics`` (J of eq. 1, J_p of eq. 2) → ``dynamics`` (M, c, J_τ, A_τ, M_t, c_t of
eq. 6–18) → ``allocation`` (the mixer, rotor limits) → ``equilibrium`` and
``capability`` (the statics: hover, the largest push). ``coordinates`` names q9's entries.
"""
