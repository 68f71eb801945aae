"""Round 4's inputs of ``tools/hostile_inputs.py --round 4``: aimed at what the round added (hardware parts as
blocks, users' parts from files, sub-step stages, the recorded force, names, read-only observations, damaged run
directories, bounds on the work), none of them named by a test."""

from __future__ import annotations

import json
from pathlib import Path

S = ["--case", "1", "--duration", "0.02", "--no-figures"]
EX = Path(__file__).resolve().parents[1] / "examples" / "hardware"

PARTS = '''
import numpy as np
from vgt7sim import Action, PartInfo
from vgt7sim.control.cfc import ComputedForceControl
from vgt7sim.hardware import ActuatorStage, Sensor, LinearJoint


class NanStage(ActuatorStage):
    acts = "substep"
    def apply(self, t, command, q, qd):
        return command * np.nan

class ShortStage(ActuatorStage):
    acts = "substep"
    def apply(self, t, command, q, qd):
        return command[:3]

class ListStage(ActuatorStage):
    def apply(self, t, command, q, qd):
        return list(command)

class RaisesStage(ActuatorStage):
    def apply(self, t, command, q, qd):
        raise ZeroDivisionError("stage broke")

class SlowAttr(ActuatorStage):
    acts = "substep"
    def mjcf_attributes(self):
        return [{"dyntype": "filter", "dynprm": "0.01"}] * 7

class QuoteAttr(ActuatorStage):
    acts = "substep"
    def mjcf_attributes(self):
        return [{"gainprm": '1" onload="x'}] * 7

class SixAttr(ActuatorStage):
    acts = "substep"
    def mjcf_attributes(self):
        return [{}] * 6

class BadDescribe(Sensor):
    def measure(self, t, q, qd):
        return q, qd
    def describe(self):
        return {"resolution": 1e-6}

class BadLinear(Sensor):
    def measure(self, t, q, qd):
        return q, qd
    def describe(self):
        class Info(PartInfo):
            kind = "badlinear"
            role = "sensor"
            def linearize(self, period, substeps):
                return [1, 2, 3]
        return Info()

class NanSensor(Sensor):
    def measure(self, t, q, qd):
        return q * np.nan, qd

class ShortSensor(Sensor):
    def measure(self, t, q, qd):
        return q[:2], qd

class SensorRaises(Sensor):
    def measure(self, t, q, qd):
        raise KeyError("no count")

class NoMeasure:
    def reset(self, rng):
        pass

class OptionsNotMap(Sensor):
    options = 5
    def measure(self, t, q, qd):
        return q, qd

class WritesDes(ComputedForceControl):
    name = "writesdes"
    def step(self, obs):
        obs.q_des[0] = 0.0
        return super().step(obs)

class ReplacesObs(ComputedForceControl):
    name = "replacesobs"
    def step(self, obs):
        obs.q = obs.q.copy()
        return super().step(obs)

class SpaceName(ComputedForceControl):
    name = "has space"

class DotsName(ComputedForceControl):
    name = ".."

class UnicodeName(ComputedForceControl):
    name = "contrôle"

class EmptyName(ComputedForceControl):
    name = ""
'''


def _toml(**sections: dict) -> str:
    out = []
    for name, table in sections.items():
        out.append(f"[{name.replace('__', '.')}]")
        for k, v in table.items():
            out.append(f"{k} = {json.dumps(v) if not isinstance(v, bool) else str(v).lower()}")
    return "\n".join(out) + "\n"


def _stage(cls: str, **opts) -> str:
    return "[[actuator.stage]]\n" + f'kind = "parts.py:{cls}"\n' + "".join(f"{k} = {json.dumps(v)}\n"
                                                                         for k, v in opts.items())


FILES = {
    "parts.py": PARTS,
    "st_nan.toml": _stage("NanStage"), "st_short.toml": _stage("ShortStage"), "st_list.toml": _stage("ListStage"),
    "st_raises.toml": _stage("RaisesStage"), "st_filter.toml": _stage("SlowAttr"), "st_quote.toml": _stage("QuoteAttr"),
    "st_six.toml": _stage("SixAttr"), "st_kind_int.toml": "[[actuator.stage]]\nkind = 5\n",
    "st_kind_empty.toml": '[[actuator.stage]]\nkind = ""\n', "st_not_list.toml": '[actuator]\nstage = "x"\n',
    "st_no_kind.toml": "[[actuator.stage]]\nsupply_voltage_V = 3\n",
    "st_builtin.toml": '[[actuator.stage]]\nkind = "os:getcwd"\n',
    "st_shipped.toml": '[[actuator.stage]]\nkind = "vgt7sim.hardware.actuators:ForceLag"\n',
    "se_desc.toml": '[sensor]\nkind = "parts.py:BadDescribe"\n', "se_lin.toml": '[sensor]\nkind = "parts.py:BadLinear"\n',
    "se_nan.toml": '[sensor]\nkind = "parts.py:NanSensor"\n', "se_short.toml": '[sensor]\nkind = "parts.py:ShortSensor"\n',
    "se_raises.toml": '[sensor]\nkind = "parts.py:SensorRaises"\n',
    "se_nomeasure.toml": '[sensor]\nkind = "parts.py:NoMeasure"\n',
    "se_optmap.toml": '[sensor]\nkind = "parts.py:OptionsNotMap"\n',
    "se_dir.toml": '[sensor]\nkind = "adir.py:X"\n',
    "dc_neg.toml": f'[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\nsupply_voltage_V = -3.0\n',
    "dc_zero_R.toml": f'[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\nresistance_ohm = 0.0\n',
    "dc_str.toml": f'[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\nlead_mm = "5"\n',
    "dc_int.toml": f'[hardware]\nname = "dcint"\n[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\nlead_mm = 5\n',
    "dc_bool.toml": f'[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\ntwist_gear = true\n',
    "dc_tiny.toml": f'[hardware]\nname = "tiny"\n[[actuator.stage]]\nkind = "{EX}/dc_motor.py:DcMotor"\n'
                    "supply_voltage_V = 1e-6\n",
    "bl_neg.toml": f'[sensor]\nkind = "{EX}/backlash_encoder.py:BacklashEncoder"\ndead_band_counts = -1.0\n',
    "bl_res6.toml": f'[sensor]\nkind = "{EX}/backlash_encoder.py:BacklashEncoder"\nresolution = [1e-7, 1e-7]\n',
    "bl_res0.toml": f'[sensor]\nkind = "{EX}/backlash_encoder.py:BacklashEncoder"\nresolution = 0.0\n',
    "bl_huge.toml": f'[hardware]\nname = "bighole"\n[sensor]\nkind = "{EX}/backlash_encoder.py:BacklashEncoder"\n'
                    "dead_band_counts = 1e6\n",
    "name_long.toml": _toml(hardware={"name": "h" * 65}), "name_dot.toml": _toml(hardware={"name": ".rig"}),
    "name_space.toml": _toml(hardware={"name": "my rig"}), "name_ideal.toml": _toml(hardware={"name": "ideal"}),
    "name_uni.toml": _toml(hardware={"name": "prüfstand"}), "name_slash.toml": _toml(hardware={"name": "a/b"}),
    "delay101.toml": _toml(actuator={"delay_periods": 101}), "lag_tiny.toml": _toml(actuator={"leg_lag_hz": 1e-9}),
    "limit_tiny.toml": _toml(hardware={"name": "weak"}, actuator={"leg_force_limit_N": 1e-9}),
    "off_big.toml": _toml(sensor={"kind": "encoders", "leg_offset_um": [1e6, 0, 0, 0, 0, 0]}),
    "res_big.toml": _toml(hardware={"name": "coarse_cal"}, sensor={"kind": "encoders", "leg_resolution_um": 5000.0}),
    "study_kind_part.toml": '[study]\nhardware = "st_nan.toml"\ncontrollers = ["cfc"]\nduration = 0.02\n'
                            '[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "study_name_long.toml": '[study]\nname = "' + "s" * 80 + '"\n[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "study_mc_int.toml": '[study]\nkind = "montecarlo"\nduration = 0.02\ncontrollers = ["cfc"]\n[montecarlo]\nsamples = 2\n'
                         '[montecarlo.factors.computation_delay]\ndistribution = "uniform"\nlow = 0\nhigh = 30\n',
    "study_mc_nan.toml": '[study]\nkind = "montecarlo"\n[montecarlo]\nsamples = 2\n[montecarlo.factors.friction]\n'
                         'distribution = "normal"\nmean = 0\nstd = inf\n',
    "study_ctl_rel.toml": '[study]\ncontrollers = ["parts.py:WritesDes"]\nduration = 0.02\n'
                          '[sweep]\nfactor = "friction"\nlevels = [0]\n',
    "cal_fmt.toml": 'format = "vgt7sim-calibration/2"\n[model]\nb1 = 0.075\n',
    "cal_extra.toml": 'format = "vgt7sim-calibration/1"\n[model]\nb1 = 0.075\ncolour = 1\n',
    "cal_off6.toml": 'format = "vgt7sim-calibration/1"\n[model]\nb1 = 0.075\nd1 = 0.05\nb2 = 0.075\nd2 = 0.05\n'
                     "h1 = 0.1\nencoder_offset = [0, 0, 0, 0, 0, 0]\n",
    "cal_neg.toml": 'format = "vgt7sim-calibration/1"\n[model]\nb1 = -0.075\nd1 = 0.05\nb2 = 0.075\nd2 = 0.05\n'
                    "h1 = 0.1\nencoder_offset = [0, 0, 0, 0, 0, 0, 0]\n",
}


#: The drive train's surfaces (0.5.0): [drive] keys, its motor and screw, identified parameter files.
DRIVE_FILES = {
    "dr_motor_half.toml": '[hardware]\nname = "m"\n[drive]\nmotor_torque_constant_NmA = 0.05\n',
    "dr_motor_zero_v.toml": ('[hardware]\nname = "m"\n[drive]\nleg_lead_mm = 5\ntwist_gear = 50\n'
                             "motor_torque_constant_NmA = 0.05\nmotor_resistance_ohm = 1\nmotor_supply_voltage_V = 0\n"),
    "dr_motor_tiny_v.toml": ('[hardware]\nname = "m"\n[drive]\nleg_lead_mm = 5\ntwist_gear = 50\n'
                             "motor_torque_constant_NmA = 0.05\nmotor_resistance_ohm = 1\n"
                             "motor_supply_voltage_V = 1e-9\n"),
    "dr_screw_neg.toml": '[hardware]\nname = "m"\n[drive]\nleg_screw_stiffness_N_per_um = -5\n',
    "dr_screw_str.toml": '[hardware]\nname = "m"\n[drive]\nleg_screw_stiffness_N_per_um = "stiff"\n',
    "dr_screw_huge.toml": '[hardware]\nname = "m"\n[drive]\nleg_screw_stiffness_N_per_um = 1e6\n',
    "dr_screw_damp_only.toml": '[hardware]\nname = "m"\n[drive]\nleg_screw_damping_Ns_per_m = 100\n',
    "dr_encoder.toml": '[hardware]\nname = "m"\n[drive]\nencoder = "motor side"\n',
    "dr_lead_zero.toml": '[hardware]\nname = "m"\n[drive]\nleg_rotor_inertia_kgm2 = 1e-6\nleg_lead_mm = 0\n',
    "id_short_drive.toml": ('format = "vgt7sim-calibration/1"\n[model]\nb1 = 0.1\nd1 = 0.075\nb2 = 0.1\nd2 = 0.075\n'
                            "h1 = 0.1\nencoder_offset = [0, 0, 0, 0, 0, 0, 0]\n[drive]\nreflected_inertia = [1, 2]\n"
                            "viscous = [0, 0, 0, 0, 0, 0, 0]\ncoulomb = [0, 0, 0, 0, 0, 0, 0]\n"),
    "id_nan_payload.toml": ('format = "vgt7sim-calibration/1"\n[model]\nb1 = 0.1\nd1 = 0.075\nb2 = 0.1\n'
                            'd2 = 0.075\nh1 = 0.1\nencoder_offset = [0, 0, 0, 0, 0, 0, 0]\npayload_mass = nan\n'),
    "id_no_viscous.toml": ('format = "vgt7sim-calibration/1"\n[model]\nb1 = 0.1\nd1 = 0.075\nb2 = 0.1\n'
                           "d2 = 0.075\nh1 = 0.1\nencoder_offset = [0, 0, 0, 0, 0, 0, 0]\n[drive]\n"
                           "reflected_inertia = [1, 1, 1, 1, 1, 1, 0]\ncoulomb = [0, 0, 0, 0, 0, 0, 0]\n"),
}


def make_files(base: Path) -> None:
    import os
    import shutil
    import subprocess
    import sys

    import numpy as np

    for name, text in {**FILES, **DRIVE_FILES}.items():
        (base / name).write_text(text)
    (base / "adir.py").mkdir()
    os.mkfifo(base / "fifo.csv")
    os.symlink("/dev/urandom", base / "random.toml")
    os.symlink(base / "loop_b.toml", base / "loop_a.toml")
    os.symlink(base / "loop_a.toml", base / "loop_b.toml")
    subprocess.run([sys.executable, "-m", "vgt7sim", "run", *S, "--hardware", "industrial", "--out", str(base / "runs")],
                   check=True, capture_output=True)
    good = base / "runs" / "case1_cfc_industrial"
    for name, change in (("q_nan", "q"), ("t_dup", "t"), ("force_short", "force"), ("strs", "err")):
        d = shutil.copytree(good, base / name)
        with np.load(d / "timeseries.npz") as z:
            s = {k: z[k] for k in z.files}
        if change == "q":
            s["q"][2, 1] = np.nan
        elif change == "t":
            s["t"][4] = s["t"][3]
        elif change == "force":
            s["force"] = s["force"][:, :6]
        else:
            s["err"] = s["err"].astype(str)
        np.savez(d / "timeseries.npz", **s)
    for name, overlay in (("ov_str", "draw me"), ("ov_tool", {"tool": {"length": -1, "radius": "x", "rgba": [1]}}),
                          ("ov_list", [1, 2])):
        d = shutil.copytree(good, base / name)
        summary = json.loads((d / "summary.json").read_text())
        summary["overlay"] = overlay
        (d / "summary.json").write_text(json.dumps(summary))


def cli_cases(base: Path) -> list[list[str]]:
    b = str(base)
    out = ["--out", f"{b}/out"]
    hw = lambda f: ["run", *S, "--hardware", f"{b}/{f}", *out]  # noqa: E731
    an = lambda f: ["analyze", "--controller", "dob-hw", "--hardware", f"{b}/{f}"]  # noqa: E731
    ctl = lambda c: ["run", *S, "--controller", f"{b}/parts.py:{c}", *out]  # noqa: E731
    return [
        # users' stages and sensors that misbehave in the run
        hw("st_nan.toml"), hw("st_short.toml"), hw("st_list.toml"), hw("st_raises.toml"), hw("st_filter.toml"),
        hw("st_quote.toml"), hw("st_six.toml"), hw("st_kind_int.toml"), hw("st_kind_empty.toml"), hw("st_not_list.toml"),
        hw("st_no_kind.toml"), hw("st_builtin.toml"), hw("st_shipped.toml"), hw("se_desc.toml"), hw("se_lin.toml"),
        hw("se_nan.toml"), hw("se_short.toml"), hw("se_raises.toml"), hw("se_nomeasure.toml"), hw("se_optmap.toml"),
        hw("se_dir.toml"),
        # the examples' parts with bad options
        hw("dc_neg.toml"), hw("dc_zero_R.toml"), hw("dc_str.toml"), hw("dc_int.toml"), hw("dc_bool.toml"),
        hw("dc_tiny.toml"), hw("bl_neg.toml"), hw("bl_res6.toml"), hw("bl_res0.toml"), hw("bl_huge.toml"),
        # the analysis of users' parts
        an("se_lin.toml"), an("st_filter.toml"), an("dc_tiny.toml"), an("bl_huge.toml"), an("st_raises.toml"),
        ["analyze", "--controller", "cfc", "--hardware", f"{EX}/backlash.toml"],
        ["analyze", "--controller", f"{b}/parts.py:WritesDes", "--hardware", f"{EX}/dc_motor.toml"],
        # names
        hw("name_long.toml"), hw("name_dot.toml"), hw("name_space.toml"), hw("name_ideal.toml"), hw("name_uni.toml"),
        hw("name_slash.toml"), ctl("SpaceName"), ctl("DotsName"), ctl("UnicodeName"), ctl("EmptyName"),
        ["mismatch", f"{b}/study_name_long.toml", *out],
        # observations
        ctl("WritesDes"), ctl("ReplacesObs"),
        # hardware values past the design
        hw("delay101.toml"), hw("lag_tiny.toml"), hw("limit_tiny.toml"), hw("off_big.toml"), an("delay101.toml"),
        ["calibrate", "--hardware", f"{b}/res_big.toml", "--out", f"{b}/c.toml"],
        ["calibrate", "--hardware", f"{EX}/backlash.toml", "--poses", "8", "--validation-poses", "2", "--out",
         f"{b}/cb.toml"],
        # files that are not files
        hw("fifo.csv"), hw("random.toml"), hw("loop_a.toml"), ["run", "--case", "1", "--path", f"{b}/fifo.csv", *out],
        ["run", *S, "--model-params", f"{b}/random.toml", *out], ["mismatch", f"{b}/loop_a.toml", *out],
        ["run", *S, "--model-params", f"{b}/cal_fmt.toml", *out], ["run", *S, "--model-params", f"{b}/cal_extra.toml", *out],
        ["run", *S, "--model-params", f"{b}/cal_off6.toml", *out], ["run", *S, "--model-params", f"{b}/cal_neg.toml", *out],
        # damaged run directories
        ["render", f"{b}/q_nan", "--still", "0.01"], ["render", f"{b}/t_dup", "--still", "0.01"],
        ["render", f"{b}/force_short", "--still", "0.01"], ["render", f"{b}/strs", "--still", "0.01"],
        ["render", f"{b}/ov_str", "--still", "0.01"], ["render", f"{b}/ov_tool", "--still", "0.01"],
        ["render", f"{b}/ov_list", "--still", "0.01"], ["export", f"{b}/ov_tool", "--rerun", f"{b}/o.rrd"],
        ["view", f"{b}/t_dup"],
        # studies over users' parts
        ["mismatch", f"{b}/study_kind_part.toml", *out], ["mismatch", f"{b}/study_mc_int.toml", *out],
        ["mismatch", f"{b}/study_mc_nan.toml", *out], ["mismatch", f"{b}/study_ctl_rel.toml", *out],
        ["mismatch", "--factor", "encoder_resolution", "--levels", "1", "--hardware", f"{b}/se_desc.toml",
         "--duration", "0.02", "--controllers", "cfc", *out],
        ["mismatch", "--factor", "velocity_filter", "--levels", "100", "--hardware", f"{EX}/backlash.toml",
         "--duration", "0.02", "--controllers", "cfc", *out],
        ["mismatch", "--factor", "force_limit", "--levels", "50", "--hardware", f"{EX}/dc_motor.toml",
         "--duration", "0.02", "--controllers", "cfc", *out],
        # plant settings
        ["run", *S, "--timestep", "0.0003", *out], ["run", *S, "--timestep", "1e-6", "--duration", "0.001", *out],
        # the drive train (0.5.0): its [drive] keys, the motor, the screw, identify and its files
        hw("dr_motor_half.toml"), hw("dr_motor_zero_v.toml"), hw("dr_motor_tiny_v.toml"), hw("dr_screw_neg.toml"),
        hw("dr_screw_str.toml"), hw("dr_screw_huge.toml"), hw("dr_screw_damp_only.toml"), hw("dr_encoder.toml"),
        hw("dr_lead_zero.toml"), an("dr_screw_huge.toml"),
        ["run", *S, "--model-params", f"{b}/id_short_drive.toml", *out],
        ["run", *S, "--model-params", f"{b}/id_nan_payload.toml", *out],
        ["run", *S, "--model-params", f"{b}/id_no_viscous.toml", *out],
        ["identify", "--duration", "inf", "--out", f"{b}/id.toml"],
        ["identify", "--candidates", "1e3", "--out", f"{b}/id.toml"],
        ["identify", "--cutoff", "1e9", "--out", f"{b}/id.toml"],
        ["identify", "--hardware", f"{b}/dr_motor_half.toml", "--out", f"{b}/id.toml"],
        ["identify", "--model-params", f"{b}/id_short_drive.toml", "--out", f"{b}/id.toml"],
        ["identify", "--plant", "screw_stiffness=-3", "--out", f"{b}/id.toml"],
        ["identify", "--out", f"{b}"],
        ["identify", "--random-robot", "3", "--plant", "drive_inertia=1", "--out", f"{b}/id.toml"],
        ["mismatch", "--factor", "screw_stiffness", "--levels", "nan", "--duration", "0.02", "--controllers", "cfc",
         *out],
        ["analyze", "--bound", "--hardware", "industrial", "--points", "1"],
        ["analyze", "--bound", "--hardware", "industrial", "--points", "-3"],
        ["analyze", "--bound", "--hardware", "nope"],
        ["analyze", "--bound", "--task", "nope.toml", "--hardware", "ideal"],
        ["analyze", "--bound", "--hardware", "ideal", "--points", "2", "--json", f"{b}/no/such/dir/b.json"],
        ["analyze", "--bound", "--hardware", "ideal", "--points", "2", "--json", "../escape.txt"],
        # crosscheck's second engine
        ["crosscheck", "--engine", "pinocchio", "--states", "-5"],
        ["crosscheck", "--engine", "pinocchio", "--states", "1", "--seed", "x"],
        ["crosscheck", "--engine", "pinocchio", "--states", "1", "--json", f"{b}/no/such/dir/p.json"],
        ["crosscheck", "--engine", "pinocchio", "--states", "1", "--json", "pin.txt"],
        ["crosscheck", "--engine", "PINOCCHIO"],
    ]


def api_cases() -> list[str]:
    head = ("import sys, numpy as np, vgt7sim\nfrom vgt7sim import *\nfrom vgt7sim.hardware import *\n"
            "p = Params.nominal()\ntry:\n    {}\nexcept Vgt7Error as e:\n"
            "    print('vgt7sim error:', e, file=sys.stderr); sys.exit(2)\n")
    snippets = [
        "load_hardware('industrial').changed_part(load_hardware('industrial').sensor, colour=1)",
        "load_hardware('industrial').changed_part(load_hardware('industrial').sensor, resolution=-1)",
        "load_hardware('ideal').without(5)", "load_hardware('industrial').with_part(object(), ComputationDelay(2))",
        "load_hardware('industrial').with_encoder_offset([1, 2])",
        "load_hardware('industrial').with_encoder_offset(np.full(7, np.nan))",
        "ActuatorChain((ForceLag(100), ComputationDelay(1)))", "ActuatorChain((5,))", "ForceLimit(-1)",
        "ForceLag(np.zeros(7))", "ComputationDelay(10**9)", "Encoders(velocity='filtered')",
        "Hardware(name='x' * 65)", "Hardware(sensor=ForceLag(10))", "HardwareInfo(parts=(5,)).delay_periods",
        "RunSpec(hardware=Hardware(name='h', actuator=ActuatorChain((ForceLimit(1e-9),))), duration=0.02, "
        "controller='cfc').validate() and run(RunSpec(hardware=Hardware(name='h', actuator=ActuatorChain(("
        "ForceLimit(1e-9),))), duration=0.02))",
        "PlantSettings(iterations=0)", "PlantSettings(control_period=1.0, timestep=0.01)",
        "RunSpec(path=b'x.csv').validate()", "RunSpec(task=[1]).validate()",
        "Drive(screw_stiffness=[1e7] * 7)", "Drive(encoder=None)", "Drive(reflected_inertia=[1, 2])",
        "DriveMotor(resistance=0.0)", "DriveMotor(transmission=[-1.0] * 7)", "DriveMotor(supply_voltage=True)",
        "__import__('vgt7sim.calibration').calibration.identify_drive(None, 'ideal', duration=1.0)",
        "__import__('vgt7sim.calibration').calibration.identify_drive(None, 'ideal', candidates=0)",
        "__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True), force_budget=-1)",
        "__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True), points=2.5)",
        "__import__('vgt7sim.analysis.bound').analysis.bound.bound('case2')",
        "ForceStatistics(white_variance=(1, -1, 1))", "ForceStatistics(white_variance=(1, 1, 1), step=float('nan'))",
        "ForceStatistics(white_variance=(1, 1, 1), step_direction=(0, 0, 0))",
        "__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True), force_budget=[1, 2])",
        "__import__('vgt7sim.analysis.bound').analysis.bound.bound(RunSpec(case=2, forces=True), force_budget='abc')",
        # the Gymnasium environment (vgt7sim.gym)
        "__import__('vgt7sim.gym').gym.TrackEnv(mismatch=[('leg_mass', 1)])",
        "__import__('vgt7sim.gym').gym.TrackEnv(mismatch={'friction': ('uniform', 5, -5)})",
        "__import__('vgt7sim.gym').gym.TrackEnv(action_bound=[1, 2])",
        "__import__('vgt7sim.gym').gym.TrackEnv(task='nope.toml')",
        "__import__('vgt7sim.gym').gym.TrackEnv(residual='cfc', controller_options={'threshold': 1})",
        "__import__('vgt7sim.gym').gym.TrackEnv(duration=0.01).step(np.zeros(7))",
        "e = __import__('vgt7sim.gym').gym.TrackEnv(duration=0.01); e.reset(seed=0); e.step(np.full(7, np.inf))",
        "e = __import__('vgt7sim.gym').gym.TrackEnv(duration=0.01); e.reset(seed=True)",
        "e = __import__('vgt7sim.gym').gym.TrackEnv(duration=0.01); e.reset(seed=0, options={'levels': {'b': 99}})",
        "e = __import__('vgt7sim.gym').gym.TrackEnv(duration=0.01, render_mode='rgb_array'); e.render()",
        "__import__('vgt7sim.validation.pinocchio_check').validation.pinocchio_check.pinocchio_crosscheck(states=10**9)",
    ]
    return [head.format(s) for s in snippets]
