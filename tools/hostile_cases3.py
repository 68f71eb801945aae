"""The inputs of ``tools/hostile_inputs.py``: command lines (with the files they name) and Python snippets."""

from __future__ import annotations

from pathlib import Path

S = ["--case", "1", "--duration", "0.02", "--no-figures"]
FILES = {
    "empty.toml": "",
    "only_task.toml": "[task]\n",
    "kind5.toml": "[task]\nkind = 5\n",
    "nolayers.toml": "[task]\nlayers = []\n",
    "axis_down.toml": "[task]\naxis = [0, 0, -1]\n",
    "axis_zero.toml": "[task]\naxis = [0, 0, 0]\n",
    "entry_far.toml": "[task]\nentry = [0, 0, 5]\n",
    "feed0.toml": "[task]\nfeed_rate = 0\n",
    "depth_neg.toml": "[task]\ndepth = -1\n",
    "case_str.toml": '[task]\ncase = "2"\n',
    "hw_name_up.toml": '[hardware]\nname = "../x"\n',
    "hw_name_int.toml": "[hardware]\nname = 5\n",
    "hw_sensor_extra.toml": '[sensor]\nkind = "ideal"\nnoise = 1\n',
    "one.csv": "t,x,y,z\n0,0,0,0.6\n",
    "dup.csv": "t,t,x,y\n0,0,0,0.6\n",
    "bom.csv": "\ufefft,x,y,z\n" + "".join(f"{k * 0.01},0,{k * 1e-4},0.6\n" for k in range(6)),
    "longcsv.csv": "t,x,y,z\n0,0,0,0.6\n1e8,0,0,0.6\n2e8,0,0,0.6\n3e8,0,0,0.6\n",
    "nowp.toml": "[path]\nwaypoints = []\ndurations = []\n",
    "dur0.toml": "[path]\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [0]\n",
    "scaling5.toml": "[path]\nscaling = 5\nwaypoints = [[0, 0, 0.6], [0.01, 0, 0.6]]\ndurations = [1]\n",
    "flatwp.toml": "[path]\nwaypoints = [1, 2, 3]\ndurations = [1]\n",
    "t0neg.toml": "[path]\nt0 = -1e9\nwaypoints = [[0, 0, 0.6], [0.001, 0, 0.6]]\ndurations = [0.05]\n",
    "levels_empty.toml": '[study]\nkind = "sweep"\n[sweep]\nfactor = "friction"\nlevels = []\n',
    "mixed.toml": '[study]\nkind = "sweep"\n[sweep]\nfactor = "friction"\nlevels = [0]\n[montecarlo]\nsamples = 2\n',
    "s_path.toml": '[study]\npath = "nope.csv"\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "s_task.toml": '[study]\ntask = "nope.toml"\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "s_hw.toml": '[study]\nhardware = "perfect"\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "s_case.toml": '[study]\ncase = 3\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "s_seed.toml": '[study]\nseed = -1\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "s_dur.toml": '[study]\nduration = 0\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "other_a.toml": '[study]\ncontrollers = ["cfc"]\nduration = 0.02\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "other_b.toml": '[study]\ncontrollers = ["cfc"]\nduration = 0.02\n[sweep]\nfactor = "friction"\nlevels = [10]\n',
}


def make_files(base: Path) -> None:
    for name, text in FILES.items():
        (base / name).write_text(text)
    (base / "adir").mkdir()
    (base / "dir.toml").mkdir()
    import subprocess
    import sys

    subprocess.run([sys.executable, "-m", "vgt7sim", "run", *S, "--out", str(base / "runs")], check=True,
                   capture_output=True)
    subprocess.run([sys.executable, "-m", "vgt7sim", "mismatch", str(base / "other_a.toml"), "--out",
                    str(base / "study")], check=True, capture_output=True)
    run = base / "runs" / "case1_cfc"
    for name, change in (("noqpos", "npz"), ("listsum", "json")):
        d = base / name
        d.mkdir()
        for f in run.iterdir():
            (d / f.name).write_bytes(f.read_bytes())
        if change == "npz":
            import numpy as np

            z = dict(np.load(d / "timeseries.npz"))
            del z["qpos"]
            np.savez(d / "timeseries.npz", **z)
        else:
            (d / "summary.json").write_text("[1, 2]\n")


def cli_cases(base: Path) -> list[list[str]]:
    b, run = str(base), str(base / "runs" / "case1_cfc")
    out = ["--out", f"{b}/out"]
    return [
        ["run", *S, "--duration", "0", *out], ["run", "--case", "1", "--duration", "nan", *out],
        ["run", "--case", "1", "--duration", "inf", *out], ["run", *S, "--seed", "99999999999999999999", *out],
        ["run", *S, "--seed", "1e3", *out], ["run", *S, "--controller", "", *out], ["run", *S, "--controller", ":", *out],
        ["run", *S, "--controller", "x.py:", *out], ["run", *S, "--controller", ":Cls", *out],
        ["run", *S, "--controller", "/etc/passwd:X", *out], ["run", *S, "--controller", f"{b}/adir:X", *out],
        ["run", "--task", "", *out], ["run", "--task", "/nonexistent.toml", *out],
        ["run", "--task", f"{b}/empty.toml", *out], ["run", "--task", f"{b}/only_task.toml", "--duration", "0.02",
                                                      "--controller", "cfc", "--no-figures", *out],
        ["run", "--task", f"{b}/kind5.toml", *out], ["run", "--task", f"{b}/nolayers.toml", *out],
        ["run", "--task", f"{b}/axis_down.toml", *out], ["run", "--task", f"{b}/axis_zero.toml", *out],
        ["run", "--task", f"{b}/entry_far.toml", *out], ["run", "--task", f"{b}/feed0.toml", *out],
        ["run", "--task", f"{b}/depth_neg.toml", *out], ["run", "--task", f"{b}/case_str.toml", *out],
        ["run", *S, "--hardware", "", *out], ["run", *S, "--hardware", f"{b}/dir.toml", *out],
        ["run", *S, "--hardware", f"{b}/hw_name_up.toml", *out], ["run", *S, "--hardware", f"{b}/hw_name_int.toml", *out],
        ["run", *S, "--hardware", f"{b}/hw_sensor_extra.toml", *out], ["run", *S, "--option", "=5", *out],
        ["run", *S, "--controller", "scm", "--option", "ga=5", *out],
        ["run", *S, "--controller", "scm", "--option", "threshold=-1", *out],
        ["run", *S, "--controller", "scm", "--option", "threshold=nan", *out],
        ["run", *S, "--controller", "scm", "--option", "backend=numba", *out],
        ["run", *S, "--controller", "scm-smooth", "--option", "blend=0", *out],
        ["run", *S, "--controller", "dob", "--option", "natural_frequency_hz=none", *out],
        ["run", *S, "--timestep", "0.00003", *out], ["run", *S, "--timestep", "1", *out],
        ["run", *S, "--timestep=-1", *out], ["run", "--case", "1", "--path", f"{b}/one.csv", *out],
        ["run", "--case", "1", "--path", f"{b}/dup.csv", *out],
        ["run", "--case", "1", "--controller", "cfc", "--no-figures", "--path", f"{b}/bom.csv", *out],
        ["run", "--case", "1", "--path", f"{b}/longcsv.csv", *out], ["run", "--case", "1", "--path", f"{b}/nowp.toml", *out],
        ["run", "--case", "1", "--path", f"{b}/dur0.toml", *out], ["run", "--case", "1", "--path", f"{b}/scaling5.toml", *out],
        ["run", "--case", "1", "--path", f"{b}/flatwp.toml", *out],
        ["run", "--case", "1", "--controller", "cfc", "--no-figures", "--path", f"{b}/t0neg.toml", *out],
        ["run", *S, "--out", ""], ["run", *S, "--out", "/proc/x"], ["run", *S, "--workers=-5", *out],
        ["run", *S, "--controller", "cfc", "--render", "--no-figures", *out],
        ["run", "--case", "1", "--controller", "cfc", "--duration", "0.5", "--redundancy", "forces", "--no-figures", *out],
        ["run", *S, "--controller", "cfc", "--body-set", "full", *out],
        ["run", "--case", "2", "--path", f"{b}/bom.csv", "--task", "drilling", *out], ["run", *S, "--ga-horizon=-3", *out],
        ["render", run, "--camera", ""], ["render", run, "--size", "0x0"], ["render", run, "--size", "99999x99999"],
        ["render", run, "--size", "640x"], ["render", run, "--still", "nan"], ["render", run, "--still=-1"],
        ["render", run, "--fps", "nan"], ["render", run, "--out", f"{b}/nodir/x.mp4", "--fps", "5", "--size", "64x48"],
        ["render", run, "--magnify", "0"], ["render", f"{b}/noqpos"], ["render", f"{b}/listsum"],
        ["mismatch", "--factor", "friction", "--levels", "", *out], ["mismatch", "--factor", "friction", "--levels", "1:2", *out],
        ["mismatch", "--factor", "friction", "--levels", "a:b:c", *out],
        ["mismatch", "--factor", "friction", "--levels", "0", "--perturb", "MODEL", *out], ["mismatch", "--list-factors"],
        ["mismatch", f"{b}/levels_empty.toml", *out], ["mismatch", f"{b}/mixed.toml", *out],
        ["mismatch", f"{b}/s_path.toml", *out], ["mismatch", f"{b}/s_task.toml", *out], ["mismatch", f"{b}/s_hw.toml", *out],
        ["mismatch", f"{b}/s_case.toml", *out], ["mismatch", f"{b}/s_seed.toml", *out], ["mismatch", f"{b}/s_dur.toml", *out],
        ["mismatch", "--factor", "friction", "--levels", "0", "--scheduler", "tcp://", *out],
        ["mismatch", "--factor", "friction", "--levels", "0", "--workers", "0", *out],
        ["mismatch", f"{b}/other_b.toml", "--out", f"{b}/study"],
        ["crosscheck", "--states=-1"], ["crosscheck", "--states", "2", "--json", "/proc/x.json"], ["mjcf", "--out", "/proc/x"],
        # calibrate, view, export, --plant, --model-params
        ["calibrate", "--poses", "5000", "--out", f"{b}/c.toml"], ["calibrate", "--poses", "6", "--validation-poses",
                                                                    "1", "--out", f"{b}/c.toml"],
        ["calibrate", "--tracker-noise", "1e-9", "--poses", "8", "--validation-poses", "2", "--out", f"{b}/c2.toml"],
        ["calibrate", "--plant", "b1=", "--out", f"{b}/c.toml"], ["calibrate", "--plant", "=1", "--out", f"{b}/c.toml"],
        ["calibrate", "--plant", f"{b}/empty.toml", "--out", f"{b}/c.toml"],
        ["calibrate", "--plant", "platform_mass=10", "--poses", "8", "--validation-poses", "2", "--out", f"{b}/c3.toml"],
        ["calibrate", "--fix", "b1,b1", "--poses", "8", "--validation-poses", "2", "--out", f"{b}/c4.toml"],
        ["calibrate", "--fix", "rot_x,rot_y,rot_z,trans_x,trans_y,trans_z", "--poses", "8", "--validation-poses", "2",
         "--out", f"{b}/c5.toml"],
        ["calibrate", "--tracker-rate", "1e-9", "--poses", "6", "--validation-poses", "1", "--out", f"{b}/c6.toml"],
        ["calibrate", "--samples", "99999", "--out", f"{b}/c.toml"], ["calibrate", "--out", "/proc/x.toml"],
        ["run", *S, "--model-params", f"{b}/empty.toml", *out], ["run", *S, "--model-params", f"{b}/dir.toml", *out],
        ["run", *S, "--plant", "b1=1e-300", "--controller", "cfc", "--no-figures", *out],
        ["view", f"{b}/noqpos"], ["view", run, "--speed", "-1"], ["export", run, "--rerun", "/proc/x.rrd"],
        ["export", f"{b}/listsum", "--rerun", f"{b}/x.rrd"], ["export", run, "--rerun", ""],
    ]


def api_cases() -> list[str]:
    head = ("import sys, numpy as np, vgt7sim\nfrom vgt7sim import *\np = Params.nominal()\ntry:\n    {}\n"
            "except Vgt7Error as e:\n    print('vgt7sim error:', e, file=sys.stderr); sys.exit(2)\n")
    snippets = [
        "run(RunSpec(case='1', duration=0.02))", "RunSpec(controller=None).validate()",
        "RunSpec(settings=None).validate()", "run(RunSpec(duration=0.02), plan='x')", "ik_solve('abc', p)",
        "ik_solve([0, 0, 0.6], None)", "p.replace(h1=-1)", "p.replace(q_min=(0.0,) * 7)",
        "plan(case_study(1).path, p, rate_hz=0)", "load_run(5)", "Setup(kp='a', kv=1)", "Hardware(actuator=5)",
        "ComputationDelay(1.5)", "load_hardware(5)", "load_task(5)", "RunSpec(forces='yes').validate()",
        "RunSpec(kp=[1, 2]).validate()", "RunSpec(controller_options=5).validate()",
        "RunSpec(task=Task()).validate()", "summarize(5)",
    ]
    return [head.format(s) for s in snippets]
