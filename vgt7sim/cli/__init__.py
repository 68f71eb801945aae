"""Command-line interface: a thin layer over functions that are also callable from Python.

    vgt7sim info                      load the plant and print its summary
    vgt7sim mjcf [--out DIR]          regenerate mjcf/vgt7.xml and mjcf/scene.xml from Params
    vgt7sim crosscheck [--engine mujoco|pinocchio] [--states N] [--seed S] [--json FILE]
                                      dynamics model vs MuJoCo's inverse dynamics (or Pinocchio's)
    vgt7sim run [--case 1|2] [--controller NAME|FILE.py:Class] [--task NAME|FILE] [--hardware NAME|FILE]
                [--forces|--no-forces] [--seed N] [--out DIR] [--render]
                                      the case studies and tasks (default: the main job), table and figures
    vgt7sim analyze [--controller C] [--hardware H] [--case 1|2] [--json FILE] [--bound [--task T]]
                                      linear stability of the sampled loop (exit 3 if one is unstable)
    vgt7sim render RUN_DIR [--camera NAME] [--fps 30] [--size 640x480] [--speed X] [--out FILE.mp4] [--still T]
                                      offscreen video (or still) of a recorded run
    vgt7sim calibrate ... · identify ... · view RUN_DIR · export RUN_DIR --rerun FILE
    vgt7sim mismatch [STUDY.toml] [--factor F --levels=A:B:N] [--case] [--controllers] [--hardware]
                     [--perturb plant|model|both] [--workers N] [--scheduler ADDR] [--out DIR]
                                      model-mismatch sweeps and Monte Carlo (resumable)

One module per subcommand (``vgt7sim.cli.run`` ...), registered in :data:`vgt7sim.cli.app.COMMANDS`.
"""

from vgt7sim.cli.app import build_parser, debug_requested, main

__all__ = ["build_parser", "debug_requested", "main"]
