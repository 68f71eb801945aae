"""``vgt7sim info``: load the plant and print its summary."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    from vgt7sim.model.kinematics import forward_kinematics
    from vgt7sim.params import Params
    from vgt7sim.sim.plant import Plant

    params = Params.nominal()
    plant = Plant(params)
    print(plant.summary())
    pose = forward_kinematics(params.q_home, params)
    print(f"home q = {params.q_home.round(6).tolist()}")
    print(f"tip at home: closed form {pose.tip.round(9).tolist()} m, MuJoCo {plant.tip.round(9).tolist()} m")
    print(f"loop-closure violation at home: {plant.loop_violation():.3g} m")
    return 0


def register(sub) -> None:
    sub.add_parser("info", help="load the plant and print its summary").set_defaults(func=run)
