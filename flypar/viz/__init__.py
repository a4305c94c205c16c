"""Pictures of the robot and its runs: matplotlib figures, Meshcat, the replay page.

``plots`` draws the paper's figures of a run; ``meshcat`` shows the robot in Meshcat
(optional); ``replay`` writes a run as a self-contained Meshcat animation. They read a
run's arrays and the robot's model, never run a simulation.
"""
