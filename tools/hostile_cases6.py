"""Round 6's inputs of ``tools/hostile_inputs.py --round 6``: aimed at this round's parts, none named by a test:
the feasibility check, ``--strict`` and ``--reserve``, drilling tasks with feed plans and supervisors, path files
whose timing is fitted, and the time scaling fed what a user might hand it."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HARD = (ROOT / "vgt7sim" / "tasks" / "data" / "hard_bone.toml").read_text()
FIT = (ROOT / "examples" / "paths" / "fit_to_drives.toml").read_text()
S = ["--duration", "0.05", "--no-figures", "--workers", "1"]


def _task(old: str, new: str) -> str:
    assert old in HARD, old
    return HARD.replace(old, new)


FILES = {
    "exp_nan.toml": _task("feed_exponent = 0.82", "feed_exponent = nan"),
    "exp_str.toml": _task("feed_exponent = 0.82", 'feed_exponent = "0.82"'),
    "ref_zero.toml": _task("reference_feed = 1.0e-3", "reference_feed = 0.0"),
    "cap_neg.toml": _task("thrust_allowed = 70.0", "thrust_allowed = -70.0"),
    "cap_tiny.toml": _task("thrust_allowed = 70.0", "thrust_allowed = 1e-9"),
    "plunge_huge.toml": _task("plunge_allowed = 45.0e-6", "plunge_allowed = 1.0"),
    "window_wide.toml": _task("breakthrough_uncertainty = 0.2e-3", "breakthrough_uncertainty = 1.0"),
    "drop_zero.toml": _task("detection_drop = 0.5", "detection_drop = 0.0"),
    "stop_int.toml": _task("stop_on_breakthrough = true", "stop_on_breakthrough = 1"),
    "ramp_long.toml": _task("ramp_time = 0.2 ", "ramp_time = 5.0 "),
    "fit_bad.toml": FIT.replace('timing = "fit"', "timing = true"),
    "fit_hold.toml": FIT.replace("waypoints = [[-0.04, -0.04, 0.58], [0.04, 0.0, 0.63], [0.0, 0.05, 0.60]]",
                                 "waypoints = [[0.0, 0.0, 0.6], [0.0, 0.0, 0.6], [0.0, 0.0, 0.6]]"),
    "fit_far.toml": FIT.replace("[0.04, 0.0, 0.63]", "[0.4, 0.0, 0.63]"),
}


def make_files(base: Path) -> None:
    for name, text in FILES.items():
        (base / name).write_text(text)


def cli_cases(base: Path) -> list[list[str]]:
    b = str(base)
    cases = [["run", "--task", f"{b}/{n}", *S] for n in FILES if not n.startswith("fit")]
    cases += [["run", "--path", f"{b}/{n}", "--case", "1", "--hardware", "budget", *S] for n in FILES
              if n.startswith("fit")]
    cases += [
        ["run", "--case", "2", "--reserve", "-1", *S], ["run", "--case", "2", "--reserve", "inf", *S],
        ["run", "--case", "2", "--reserve", "x", *S], ["run", "--case", "2", "--reserve", "0.999", "--hardware",
                                                        "budget", "--strict", *S],
        ["run", "--case", "2", "--strict", *S], ["run", "--task", "hard_bone", "--hardware", "budget", "--strict",
                                                 "--controller", "cfc", *S],
        ["analyze", "--feasibility", "--task", "nothing"], ["analyze", "--feasibility", "--case", "3"],
        ["analyze", "--feasibility", "--hardware", "ideal", "--case", "1"],
        ["analyze", "--feasibility", "--case", "1", "--hardware", "budget", "--json", f"{b}/nowhere/x.json"],
        ["analyze", "--feasibility", "--case", "1", "--hardware", "budget", "--json", f"{b}/x.txt"],
        ["analyze", "--feasibility", "--case", "1", "--hardware", "budget", "--no-fix", "--reserve", "0.95"],
    ]
    return cases


def api_cases() -> list[str]:
    head = ("import sys, warnings, numpy as np, vgt7sim\nfrom vgt7sim import *\n"
            "from vgt7sim.planning.feasibility import *\nfrom vgt7sim.planning.time_scaling import *\n"
            "from vgt7sim.model.dynamics import DynamicsModel\np = Params.nominal()\ntry:\n    {}\n"
            "except Vgt7Error as e:\n    print('vgt7sim error:', e, file=sys.stderr); sys.exit(2)\n")
    one = "s = np.linspace(0, 1, 11); o = np.ones((11, 1))\n"
    snippets = [
        one + "print(time_optimal(s[::-1], o, 0 * o, 0 * o, -o, o))",
        one + "print(time_optimal(s, o, 0 * o, 0 * o, o, -o))",
        one + "print(time_optimal(s, o * np.nan, 0 * o, 0 * o, -o, o))",
        one + "print(time_optimal(s, o, 0 * o, 0 * o, -o, o, x_start=-1.0))",
        "print(feasibility(DynamicsModel(p), np.zeros(2), np.tile(p.q_home, (2, 1)), np.zeros((2, 7)), "
        "np.zeros((2, 7)), DriveLimits(np.full(7, 100.0)), ForceEnvelope(np.zeros((3, 3)))))",
        "print(feasibility(DynamicsModel(p), np.zeros(2), np.tile(p.q_home, (2, 1)), np.zeros((2, 7)), "
        "np.zeros((2, 7)), DriveLimits(np.full(7, 100.0)), ForceEnvelope(np.full((2, 3), np.nan))))",
        "print(check_reserve('0.1'))",
        "from vgt7sim.tasks.registry import load_task; print(load_task('hard_bone').slower(0.0))",
        "from vgt7sim.tasks.registry import load_task; print(load_task('hard_bone').slower(float('nan')))",
    ]
    return [head.format(s.replace("\n", "\n    ")) for s in snippets]
