"""The dynamic identification of a simulated robot as built: its drives' reflected inertia, viscous and dry
friction and its payload's mass, from one excitation run (``vgt7sim identify``).

1. Choose the excitation (:mod:`.excitation`): ``candidates`` random ones, the one whose planned motion gives the
   scaled regressor the smallest condition number (:func:`~vgt7sim.calibration.drive_fit.condition_number`).
2. Run it on the plant under ``cfc`` told the hardware less its drive (a controller that does not know what is being
   identified), reading only what the hardware lets a user read: the encoders (the sensor's measurement) and the
   commanded force. The force applied is the command through the actuator the hardware declares
   (:func:`~vgt7sim.calibration.drive_fit.applied_force`: the stages' own linear models, its delay, its lag sub-step by
   sub-step, a user's stage whose model is exact, its force limit
   on the lagged force), clipped first to its motor's line (:func:`motor_bounds`).
3. Fit (:func:`~vgt7sim.calibration.drive_fit.fit`) on the model the user gives (``base``: its geometry, a
   calibrated one if they have it).

Only step 2 steps the MuJoCo plant.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import vgt7sim.libm as libm
from vgt7sim.calibration.drive_fit import (
    JOINTS,
    TERMS,
    UNITS,
    DriveFit,
    applied_force,
    condition_number,
    fit,
    payload_offset,
    prepare,
)
from vgt7sim.calibration.excitation import Excitation, random_excitation
from vgt7sim.errors import CalibrationError
from vgt7sim.hardware import Drive, Hardware, load_hardware
from vgt7sim.lti import hardware_model
from vgt7sim.params import Params, Payload
from vgt7sim.sim.settings import PlantSettings

#: The ranges of :func:`random_drive_robot`'s draws: log-uniform inertia [kg on a leg, kg m^2 on the twist],
#: uniform viscous [N s/m, N m s/rad] and dry friction [N, N m], uniform payload [kg].
DRAWS = {"leg_inertia": (0.5, 10.0), "twist_inertia": (1e-3, 1e-2), "leg_viscous": (0.0, 50.0),
         "twist_viscous": (0.0, 0.05), "leg_coulomb": (5.0, 30.0), "twist_coulomb": (0.02, 0.2),
         "payload": (0.0, 1.0)}


#: The actuator stages whose effect on the force applied the identification models beyond their linear models (the
#: force limit, the motor's line, the drive being identified). Every stage whose linear model is its whole effect
#: (``linear_exact``: a delay, a lag, a user's filter) is run by its model (:func:`applied_force`); a hardware with
#: another stage is refused.
MODELLED_STAGES = ("force-limit", "drive-motor")
#: The sensors whose readings the identification models (exact joints, or quantised encoders: a count's error is
#: white noise to the fit); a hardware with another is refused.
MODELLED_SENSORS = ("encoders",)


def random_drive_robot(rng: np.random.Generator, *, base: Params | None = None,
                       hardware: str | Hardware = "industrial") -> tuple[Params, Hardware, dict]:
    """A robot with random drives and payload (:data:`DRAWS`) behind ``hardware``'s other parts.

    Returns:
        ``(plant_params, hardware, truth)``: the truth as :meth:`DriveIdentification.values` names it.
    """
    base = base or Params.nominal()
    d = DRAWS

    def loguniform(lo, hi, n):
        return libm.exp(rng.uniform(libm.log(lo), libm.log(hi), n))

    inertia = np.concatenate((loguniform(*d["leg_inertia"], 6), loguniform(*d["twist_inertia"], 1)))
    viscous = np.concatenate((rng.uniform(*d["leg_viscous"], 6), rng.uniform(*d["twist_viscous"], 1)))
    coulomb = np.concatenate((rng.uniform(*d["leg_coulomb"], 6), rng.uniform(*d["twist_coulomb"], 1)))
    payload = float(rng.uniform(*d["payload"]))
    hw = load_hardware(hardware)
    drive = Drive(reflected_inertia=inertia, viscous=viscous, coulomb=coulomb)
    hw = hw.with_part(hw.find(Drive), drive).renamed(f"{hw.name}-asbuilt")
    params = base.replace(payload=Payload(payload, payload_offset(base)))
    truth = {"inertia": inertia, "viscous": viscous, "coulomb": coulomb, "payload_mass": payload}
    return params, hw, truth


def choose_excitation(params: Params, rng: np.random.Generator, *, candidates: int = 8, duration: float = 20.0,
                      rate_hz: float = 100.0) -> tuple[Excitation, list[float]]:
    """Step 1 of the module docstring: the best of ``candidates`` and every candidate's condition number (the
    planned motion sampled at ``rate_hz``)."""
    if not (isinstance(candidates, int) and 1 <= candidates <= 1000):
        raise CalibrationError(f"candidates must be a whole number in [1, 1000], got {candidates!r}")
    best, conds = None, []
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    for _ in range(candidates):
        exc = random_excitation(params, rng, duration=duration)
        cond = condition_number(params, *exc.sample(t))
        conds.append(cond)
        if cond == min(conds):
            best = exc
    return best, conds


def _told(hardware: Hardware) -> Hardware:
    drive = hardware.find(Drive)
    return hardware if drive is None else hardware.without(drive)


def excite(exc: Excitation, plant_params: Params | None, hardware: Hardware, *, base: Params, seed: int = 0,
           progress: Callable[[str], None] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 2 of the module docstring: ``(t, readings, commands)`` (N,), (N, 7), (N, 7) of one excitation run."""
    from vgt7sim.sim.loop import ClosedLoop
    from vgt7sim.sim.spec import RunSpec

    spec = RunSpec(case=2, controller="cfc", hardware=hardware, controller_hardware=_told(hardware),
                   plant_params=plant_params, model_params=base, seed=seed)
    plan = exc.plan(base, 1.0 / spec.settings.control_period)
    loop = ClosedLoop(spec, plan)
    n = len(plan) - 1
    t, q, f = np.empty(n), np.empty((n, 7)), np.empty((n, 7))
    for k in range(n):
        step = loop.advance()
        t[k], q[k], f[k] = step.observation.t, step.observation.q, step.action.force
        if progress is not None and k % 5000 == 4999:
            progress(f"  excitation: {t[k]:.0f} of {plan.t[-1]:.0f} s")
    return t, q, f


def motor_bounds(info, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The least and the most force (N, 7) that the motor the hardware ``info`` declares passes at the measured
    speeds ``qd`` (N, 7) (:mod:`vgt7sim.hardware.motor`: it clips the command before the lag), or None."""
    motor = info.part("drive-motor")
    return None if motor is None else motor.limits(qd)


@dataclass(frozen=True)
class DriveIdentification:
    """One identification: the fit, the excitation chosen, what it took and (simulated robots) the truth.

    Attributes:
        fit: the :class:`~vgt7sim.calibration.drive_fit.DriveFit`.
        base: the model it was identified on (its geometry); :attr:`params` adds the payload found.
        conditions: each candidate excitation's condition number; the least was run.
        duration: the excitation's plant time [s].
        wall_s: wall-clock time [s].
        truth: the robot's own values (None: unknown).
    """

    fit: DriveFit
    base: Params
    conditions: list[float]
    duration: float
    wall_s: float
    truth: dict | None = None

    @property
    def params(self) -> Params:
        """The model with the payload found (the geometry and encoder offsets of ``base``)."""
        return self.base.replace(payload=Payload(self.fit.payload_mass, payload_offset(self.base)))

    def drive(self) -> Drive:
        """The drives found, as a hardware part."""
        return Drive(reflected_inertia=self.fit.field("inertia"), viscous=self.fit.field("viscous"),
                     coulomb=self.fit.field("coulomb"))

    def errors(self) -> dict[str, np.ndarray] | None:
        """Relative error of each estimate against the truth, per term (7,) and the payload's absolute [kg]."""
        if self.truth is None:
            return None
        out = {term: self.fit.field(term) / np.asarray(self.truth[term]) - 1.0 for term in TERMS if term != "viscous"}
        out["viscous"] = self.fit.field("viscous") - np.asarray(self.truth["viscous"])  # absolute: it may be ~0
        out["payload_mass"] = np.array([self.fit.payload_mass - self.truth["payload_mass"]])
        return out

    def report(self) -> str:
        f = self.fit
        lines = [f"dynamic identification: {f.rows} equations from {self.duration:g} s of excitation (the best of "
                 f"{len(self.conditions)} candidates, condition number {min(self.conditions):.1f}); fit condition "
                 f"number {f.condition_number:.1f}, weakest direction {f.weakest}; {self.wall_s:.1f} s",
                 "| joint | " + " | ".join(f"{t} (+-1 sd)" + (" / true" if self.truth else "") for t in TERMS) + " |",
                 "|---|" + "---:|" * len(TERMS)]
        for j, name in enumerate(JOINTS):
            cells = []
            for term in TERMS:
                v, s = f.field(term)[j], f.std[7 * TERMS.index(term) + j]
                unit = UNITS[term][j == 6]
                cell = f"{v:.4g} +- {s:.2g} {unit}"
                if self.truth:
                    cell += f" / {self.truth[term][j]:.4g}"
                cells.append(cell)
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        pay = f"payload {f.payload_mass:.4f} +- {f.std[21]:.2g} kg"
        lines.append(pay + (f" (true {self.truth['payload_mass']:.4f})" if self.truth else ""))
        return "\n".join(lines)

    def as_dict(self) -> dict:
        out = {"fit": self.fit.as_dict(), "conditions": self.conditions, "duration_s": self.duration,
               "wall_s": self.wall_s}
        if self.truth is not None:
            out["truth"] = {k: np.asarray(v).tolist() for k, v in self.truth.items()}
        return out


def identify_drive(plant_params: Params | None, hardware: str | Hardware, *, base: Params | None = None,
                   duration: float = 20.0, candidates: int = 8, seed: int = 0, cutoff_hz: float = 8.0,
                   truth: dict | None = None, progress: Callable[[str], None] | None = None) -> DriveIdentification:
    """Identify the drives and the payload of a simulated robot (module docstring).

    Args:
        plant_params: the robot's parameters (nominal if None).
        hardware: the robot's hardware, its drives included.
        base: the model to identify on (nominal if None): its geometry and encoder offsets.
        duration: the excitation's plant time [s].
        candidates: random excitations to choose among.
        seed: seed of the excitations and the run's random sources.
        cutoff_hz: the low pass on the readings and commands [Hz].
        truth: the robot's values, when known, for the report.
    """
    start = time.perf_counter()
    hw = load_hardware(hardware)
    unknown = [p.kind for p in hw.info().parts
               if p.role == "actuator" and p.kind not in MODELLED_STAGES and not p.linear_exact]
    if unknown:
        raise CalibrationError(f"identify: hardware {hw.name}'s actuator stage {unknown[0]} changes the force applied "
                               "in a way the identification does not model (it models "
                               f"{', '.join(MODELLED_STAGES)}): the fit would take what it does to the force for the "
                               "drive's inertia and friction")
    sensors = [p.kind for p in hw.info().parts if p.role == "sensor" and p.kind not in MODELLED_SENSORS]
    if sensors:
        raise CalibrationError(f"identify: hardware {hw.name}'s sensor {sensors[0]} reads the joints in a way the "
                               f"identification does not model (it models exact joints and {', '.join(MODELLED_SENSORS)}"
                               "): the fit would take its error for the drive's dynamics")
    base = base or Params.nominal()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    exc, conds = choose_excitation(base, rng, candidates=candidates, duration=duration)
    if progress is not None:
        progress(f"excitation: the best of {candidates} (condition number {min(conds):.1f}); running {duration:g} s")
    t, q, f = excite(exc, plant_params, hw, base=base, seed=seed, progress=progress)
    info = _told(hw).info()
    period = float(np.mean(np.diff(t)))
    motor = motor_bounds(info, np.gradient(q, period, axis=0))
    substeps = PlantSettings().substeps
    applied = applied_force(f if motor is None else np.clip(f, *motor), hardware_model(info, period, substeps),
                            substeps=substeps, limit=info.force_limit)
    data = prepare(t, q, applied, delay=0.0, cutoff_hz=cutoff_hz)
    result = fit(base, *data, rate_hz=1.0 / period, cutoff_hz=cutoff_hz)
    return DriveIdentification(fit=result, base=base, conditions=conds, duration=duration,
                               wall_s=time.perf_counter() - start, truth=truth)
