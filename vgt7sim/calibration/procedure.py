"""The calibration procedure: choose poses, measure the robot at them, identify its geometry, validate on poses the
fit did not use (:func:`calibrate`), and a robot as built to try it on (:func:`random_robot`).

Known only in simulation, and reported beside every estimate: the plant's true parameters (its ``Params``, its
encoders' true offsets and the tracker's true pose), so that each parameter's error, not only its standard
deviation, is in the report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vgt7sim.calibration.identify import Identification, check_design, identify
from vgt7sim.calibration.measure import SETTLE_S, Measurements, measure_poses
from vgt7sim.calibration.model import PARAMETER_NAMES, pack, predict
from vgt7sim.calibration.poses import candidate_poses, observability, select_poses
from vgt7sim.errors import CalibrationError
from vgt7sim.hardware import Hardware, load_hardware
from vgt7sim.model.kinematics import tip_jets
from vgt7sim.params import Module, Params
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.sim.tracker import Tracker

#: The error sizes of :func:`random_robot` (one standard deviation): b, d of each module and h1 [m], the legs'
#: encoder offsets [m], the twist's [rad]; the issue's robot as built.
AS_BUILT = {"geometry": 1e-3, "leg_offset": 0.5e-3, "twist_offset": 1e-3}


def random_robot(rng: np.random.Generator, *, base: Params | None = None, hardware: str | Hardware = "ideal",
                 geometry: float = AS_BUILT["geometry"], leg_offset: float = AS_BUILT["leg_offset"],
                 twist_offset: float = AS_BUILT["twist_offset"]) -> tuple[Params, Hardware, dict[str, float]]:
    """A robot as built: b, d of each module and h1 off by normal errors of ``geometry`` [m], the legs' encoders
    offset by ``leg_offset`` [m] and the twist's by ``twist_offset`` [rad] (standard deviations).

    Returns:
        ``(plant_params, hardware, levels)``: the plant's parameters, ``hardware`` with the offsets in its encoders,
        and the draws as the mismatch factors name them (mm, mrad: ``b1``, ``leg3_offset``, ``twist_offset`` ...).
    """
    base = base or Params.nominal()
    g = rng.normal(0.0, geometry, 5)
    off = np.concatenate((rng.normal(0.0, leg_offset, 6), rng.normal(0.0, twist_offset, 1)))
    m1, m2 = base.module1, base.module2
    params = base.replace(module1=Module(b=m1.b + g[0], d=m1.d + g[1]), module2=Module(b=m2.b + g[2], d=m2.d + g[3]),
                          h1=base.h1 + g[4])
    hw = load_hardware(hardware).with_encoder_offset(off)
    levels = {**{n: float(v * 1e3) for n, v in zip(("b1", "d1", "b2", "d2", "h1"), g, strict=True)},
              **{f"leg{i + 1}_offset": float(off[i] * 1e3) for i in range(6)}, "twist_offset": float(off[6] * 1e3)}
    return params, hw, levels


def true_vector(plant_params: Params, hardware: str | Hardware, tracker: Tracker) -> np.ndarray:
    """The parameter vector of the plant itself (its geometry, its encoders' true offsets, the tracker's pose)."""
    offsets = load_hardware(hardware).encoder_offset
    return pack(plant_params.replace(encoder_offset=offsets), tracker.rotation.T, -tracker.rotation.T @ tracker.position)


def model_tip_error(model: Params, plant_params: Params, true_offset, joints: np.ndarray) -> np.ndarray:
    """The tip error a model makes at the joint readings it drives to: ``|P_true(q + o_model - o_true) -
    P_model(q)|`` at each of ``joints`` (N, 7) [m], the model's joints (its readings less its offsets)."""
    true_q = joints + np.asarray(model.encoder_offset) - np.asarray(true_offset)
    zero = np.zeros_like(joints)
    believed = tip_jets(joints, zero, model, check=False).pos
    actual = tip_jets(true_q, zero, plant_params, check=False).pos
    return np.linalg.norm(actual - believed, axis=-1)


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`.

    Attributes:
        identification: the fit (estimate, standard deviations, identifiability).
        params: the calibrated model (``identification.params``): what ``--model-params`` reads back.
        fit: the measurements at the poses of the fit.
        validation: the measurements at the validation poses.
        selection: how the fit's poses were chosen.
        truth: the plant's own parameter vector (simulation only).
        validation_residual: the distance between the tracker's reading and the calibrated model's prediction at each
            validation pose (N,) [m].
        observability: the indices of the fit's poses (:func:`~vgt7sim.calibration.poses.observability`).
        seconds: wall time of the whole procedure [s], and of its parts.
        settings: what was asked (poses, noise, hardware, settling...).
    """

    identification: Identification
    fit: Measurements
    validation: Measurements
    selection: str
    truth: np.ndarray
    validation_residual: np.ndarray
    observability: dict
    seconds: dict[str, float]
    settings: dict = field(default_factory=dict)

    @property
    def params(self) -> Params:
        return self.identification.params

    def table(self) -> list[dict]:
        """One row per parameter: estimate, standard deviation, error against the plant [mm, mrad]."""
        return self.identification.table(self.truth)

    def report(self) -> str:
        """The calibration as text: poses, fit, identifiability, each parameter, validation, time."""
        ident = self.identification
        idf = ident.identifiability
        n = self.settings.get("samples", 1)
        lines = [f"calibration: {ident.poses} poses ({self.selection}), tracker noise "
                 f"{ident.noise * math.sqrt(n) * 1e6:.4g} um" + (f" (the mean of {n} samples per pose: "
                                                                  f"{ident.noise * 1e6:.3g} um)" if n > 1 else "") + ", "
                 f"{self.settings.get('hardware', 'ideal')} encoders, statically settled ({SETTLE_S * 1e3:g} ms hold)",
                 f"fit: residual RMS {ident.residual_rms * 1e6:.3f} um per axis, largest {ident.residual_max * 1e6:.3f}"
                 f" um, {ident.evaluations} evaluations",
                 f"identifiability: {idf.rank} of {len(PARAMETER_NAMES)} directions fitted, condition number "
                 f"{idf.condition_number:.4g}; weakest: {idf.weakest}"]
        lines += [f"  fixed: {f}" for f in idf.fixed]
        lines.append(f"  {'parameter':12s} {'estimate':>14s} {'std':>10s} {'error':>10s}")
        for row in self.table():
            lines.append(f"  {row['parameter']:12s} {row['estimate']:14.6f} {row['std']:10.6f} {row['error']:10.6f} "
                         f"{row['unit']}")
        v = self.validation_residual
        lines.append(f"validation on {len(v)} other poses: tracker against the calibrated model, RMS "
                     f"{math.sqrt(float(np.mean(v**2))) * 1e6:.2f} um, largest {v.max() * 1e6:.2f} um")
        lines.append("time: " + ", ".join(f"{k} {s:.2f} s" for k, s in self.seconds.items()))
        return "\n".join(lines)

    def as_dict(self) -> dict:
        """A JSON-ready record of the calibration."""
        ident = self.identification
        idf = ident.identifiability
        return {"poses": ident.poses, "selection": self.selection, "noise_um": ident.noise * 1e6,
                "residual_rms_um": ident.residual_rms * 1e6, "residual_max_um": ident.residual_max * 1e6,
                "evaluations": ident.evaluations, "condition_number": idf.condition_number, "rank": idf.rank,
                "fixed": list(idf.fixed), "weakest": idf.weakest,
                "singular_values": idf.singular_values.tolist(), "parameters": self.table(),
                "validation_rms_um": math.sqrt(float(np.mean(self.validation_residual**2))) * 1e6,
                "validation_max_um": float(self.validation_residual.max()) * 1e6,
                "observability": self.observability, "seconds": self.seconds, "settings": self.settings}


def calibrate(plant_params: Params | None = None, hardware: str | Hardware = "ideal", tracker: Tracker | None = None,
              *, poses: int = 50, selection: str = "d-optimal", validation_poses: int = 30, candidates: int = 2000,
              model: Params | None = None, seed: int = 0, fix: tuple[str, ...] = (),
              settings: PlantSettings | None = None, samples: int = 1, task_joints: np.ndarray | None = None,
              progress: Callable[[str], None] | None = None) -> Calibration:
    """Calibrate a robot: choose poses, measure them on the plant, identify, validate.

    Args:
        plant_params: the robot as built (nominal if None): its geometry is what the calibration finds.
        hardware: the robot's hardware; its encoders' zero offsets are found too.
        tracker: the tracker (a default 10 um tracker at a random pose a few degrees and centimetres off if None).
        poses: how many poses the fit uses.
        selection: ``d-optimal``, ``i-optimal`` or ``random`` (:mod:`vgt7sim.calibration.poses`).
        validation_poses: how many other poses, drawn at random, validate the result.
        candidates: how many candidate poses the selection chooses among.
        model: the nominal model the calibration starts from (what the controller had).
        seed: seeds every random draw (the candidates, the tracker's pose when drawn, the noises).
        fix: parameters to hold at the model's values, by name.
        settings: the plant's settings.
        task_joints: for ``i-optimal``: the joints whose tip the calibration should serve best (a task's planned
            path; None: the workspace).
        samples: the tracker's samples averaged per pose (:func:`~vgt7sim.calibration.measure.measure_poses`).
        progress: called with a status line at each stage.

    Raises:
        CalibrationError: too few poses, a pose out of reach, a tracker too noisy for the poses (see
            :func:`~vgt7sim.calibration.identify.identify`).
    """
    for name, value, low, high in (("candidates", candidates, 1, 100000), ("validation_poses", validation_poses, 1, 10000),
                                   ("samples", samples, 1, 10000), ("poses", poses, 1, candidates)):
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            extra = f" (at most the {candidates} candidate poses they are chosen from)" if name == "poses" else ""
            raise CalibrationError(f"{name} must be an integer in [{low}, {high}]{extra}, got {value!r}")
    say = progress or (lambda _msg: None)
    model = model or Params.nominal()
    plant_params = plant_params or Params.nominal()
    rng_poses, rng_tracker, rng_measure = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3))
    tracker = tracker or Tracker.placed_at_random(rng_tracker)
    start = time.perf_counter()
    cand = candidate_poses(model, candidates + validation_poses, rng_poses)
    chosen = select_poses(cand[:candidates], poses, model, selection=selection, task_joints=task_joints)
    # the encoders' counts and noise read the legs: about one to one at the tip, and a count's error, the same at
    # every sample of a resting pose, does not average away
    info = load_hardware(hardware).info()
    encoder = float(np.max(np.sqrt(np.asarray(info.resolution[:6]) ** 2 / 12.0 + np.asarray(info.noise[:6]) ** 2)))
    tracked = tracker.noise / math.sqrt(samples)
    noise = math.hypot(tracked, encoder)
    what = (f"a tracker noise of {tracked * 1e6:g} um" if encoder <= tracked else
            f"encoders whose counts of {max(info.resolution[:6]) * 1e6:g} um read the legs to +-{encoder * 1e6:.3g} um")
    check_design(cand[chosen], pack(model, np.eye(3), np.zeros(3)), model, noise=noise, fix=fix, what=what)
    t_select = time.perf_counter()
    say(f"calibration: {poses} poses chosen ({selection}) of {candidates}; measuring")
    fit = measure_poses(cand[chosen], plant_params, hardware, tracker, rng_measure, settings=settings, samples=samples)
    val = measure_poses(cand[candidates:], plant_params, hardware, tracker, rng_measure, settings=settings,
                        samples=samples)
    t_measure = time.perf_counter()
    say("calibration: identifying")
    ident = identify(fit.readings, fit.tracker, model, noise=tracker.noise / math.sqrt(samples), fix=fix)
    t_identify = time.perf_counter()
    residual = np.linalg.norm(predict(ident.x, val.readings, model) - val.tracker, axis=-1)
    hw_name = load_hardware(hardware).name
    return Calibration(identification=ident, fit=fit, validation=val, selection=selection,
                       truth=true_vector(plant_params, hardware, tracker), validation_residual=residual,
                       observability=observability(fit.readings, model, noise=tracker.noise or 1e-6),
                       seconds={"select": t_select - start, "measure": t_measure - t_select,
                                "identify": t_identify - t_measure, "total": time.perf_counter() - start},
                       settings={"hardware": hw_name, "seed": seed, "candidates": candidates, "samples": samples,
                                 "validation_poses": validation_poses, "fix": list(fix),
                                 "tracker_rate_hz": tracker.rate_hz, "tracker_latency_s": tracker.latency_s})
