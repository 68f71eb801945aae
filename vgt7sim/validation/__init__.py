"""Checks of the model against the plant: the dynamics cross-check with mj_inverse, the loop-stiffness study
and the SCM fitness against outcomes measured on MuJoCo.
"""
