"""The true plant and the closed loop: plant settings, the MJCF generated from Params, the MuJoCo plant (the
only MuJoCo stepping in the package) and the control loop.
"""
