"""What the robot is: its parameters, its URDF and MJCF, its Pinocchio model and its mechanics.

``coordinates`` (q9's entries) → ``params`` (RobotParams) → ``urdf`` (the file) →
``model`` (Pinocchio, the loop constraint, q9 ↔ Pinocchio's state) → ``kinematics`` (J of
eq. 1, J_p of eq. 2) → ``dynamics`` (M, c, J_τ, A_τ, M_t, c_t of eq. 6–18) → ``robot``
(:class:`~flypar.robot.robot.Robot`: the model with those as methods, ``load_robot``) →
``allocation`` (the mixer, rotor limits) → ``equilibrium`` and ``capability`` (the
statics: hover, the largest push) → ``mjcf`` (the robot for MuJoCo, at its hover).
"""
