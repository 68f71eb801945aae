"""The controller's model of the machine: closed-form kinematics (eqs 1-11) and virtual-work dynamics
(eqs 13-16). numpy only: nothing here imports MuJoCo (architecture rule 1; a test walks the import graph).
"""
