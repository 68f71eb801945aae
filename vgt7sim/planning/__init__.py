"""From Cartesian paths to desired joint trajectories: paths, the eq-12 KKT algebra, one-point IK and the
planner. numpy and scipy only, never MuJoCo.
"""
