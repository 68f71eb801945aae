"""Measuring the robot at calibration poses: the MuJoCo plant brought to each pose, its encoders and the tracker read.

**How a pose is reached: statically settled.** The robot is commanded to a pose by its encoder readings; its true
joints are then the readings less the encoders' true zero offsets (what no one knows before the calibration). The
plant is put there, at rest with its loops assembled, and held by its drives with the force that balances gravity in
the plant (:meth:`~vgt7sim.sim.plant.Plant.holding_force`) for ``settle_s``; then its encoders (the hardware's
sensor: counts, noise, offsets) and the tracker read it. Why not drive it there with a controller: the calibration
uses the readings it actually reads, so how closely a controller reaches its target does not enter, and a
controller would cost a second of simulated settling per pose for the same measurement. What holding adds to the
kinematics is the loops' give under the load (0.01 um on the nominal robot), which the tracker sees as the real
robot's would.

The plant is the simulator's truth and the only MuJoCo here; the identification (:mod:`.identify`) never sees it.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from vgt7sim.errors import AssemblyError, CalibrationError, JointLimitError
from vgt7sim.hardware import Hardware, load_hardware
from vgt7sim.model.kinematics import check_limits
from vgt7sim.params import Params
from vgt7sim.sim.plant import Plant
from vgt7sim.sim.settings import PlantSettings
from vgt7sim.sim.tracker import Tracker

#: How long a pose is held before it is read [s].
SETTLE_S = 0.02
#: The longest a pose may be held for its tracker samples [s].
MAX_HOLD_S = 60.0


@dataclass(frozen=True)
class Measurements:
    """What a calibration measured at its poses.

    Attributes:
        targets: the encoder readings commanded (N, 7) [m, rad].
        readings: the encoder readings read at rest (N, 7) [m, rad].
        tracker: the tracker's reading of the tip, in its frame (N, 3) [m].
        q_true: the plant's true joints (N, 7) (known only in simulation).
        tip_true: the plant's true tip in {0} (N, 3) [m] (likewise).
    """

    targets: np.ndarray
    readings: np.ndarray
    tracker: np.ndarray
    q_true: np.ndarray
    tip_true: np.ndarray


def measure_poses(targets: np.ndarray, plant_params: Params | None, hardware: str | Hardware, tracker: Tracker,
                  rng: np.random.Generator, *, settings: PlantSettings | None = None,
                  settle_s: float = SETTLE_S, samples: int = 1) -> Measurements:
    """Bring the plant to each target reading and read its encoders and the tracker (module docstring).

    Args:
        targets: the encoder readings to command (N, 7) [m, rad].
        plant_params: the true robot's parameters (nominal if None).
        hardware: the robot's hardware (its sensor reads the joints: offsets, counts, noise).
        tracker: the tracker (reset here with a stream of ``rng``).
        rng: the random source (seeded): the encoders' noise and the tracker's.
        settings: the plant's settings.
        settle_s: how long each pose is held before it is read [s].
        samples: how many of the tracker's samples (at its rate; every period without one) are averaged per pose,
            with the encoders read at each (a static pose read for longer: the noise falls as 1 / sqrt(samples)).

    Raises:
        CalibrationError: a target whose true joints are outside the limits or cannot be assembled (naming it).
    """
    targets = np.asarray(targets, dtype=float)
    if isinstance(samples, bool) or not isinstance(samples, int) or not 1 <= samples <= 10000:
        raise CalibrationError(f"samples must be an integer in [1, 10000], got {samples!r}")
    plant_params = plant_params or Params.nominal()
    hw = load_hardware(hardware)
    offset = np.asarray(hw.encoder_offset)
    plant = Plant(plant_params, settings)
    sensor = copy.deepcopy(hw.sensor)
    sensor_rng, tracker_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(
        int(rng.integers(2**63))).spawn(2))
    period = plant.settings.control_period
    steps = max(1, math.ceil(settle_s / period - 1e-9))
    per_pose = (samples / tracker.rate_hz if tracker.rate_hz else samples * period) + tracker.latency_s
    if per_pose > MAX_HOLD_S:
        raise CalibrationError(f"the tracker ({tracker.rate_hz} Hz, latency {tracker.latency_s:g} s) needs "
                               f"{per_pose:.3g} s of holding per pose for {samples} sample(s); more than "
                               f"{MAX_HOLD_S:g} s is not a calibration a robot would do (fewer samples, a faster tracker)")
    wait = math.ceil(((1.0 / tracker.rate_hz if tracker.rate_hz else 0.0) + tracker.latency_s) / period) + 2
    readings, seen, q_true, tips = (np.empty((len(targets), n)) for n in (7, 3, 7, 3))
    for k, target in enumerate(targets):
        q = target - offset
        try:
            check_limits(q, plant_params)
            plant.reset(q)
        except JointLimitError as exc:
            raise CalibrationError(f"pose {k} is out of reach: its true joints (the readings {np.round(target, 6)} "
                                   f"less the encoders' offsets) have {exc}") from None
        except AssemblyError as exc:
            raise CalibrationError(f"pose {k} is out of reach: {exc}") from None
        sensor.reset(sensor_rng)  # the plant's clock starts again at each pose; the random streams go on
        tracker.reset(tracker_rng)
        hold = plant.holding_force()
        for _ in range(steps):
            plant.step(hold)
        got: list[np.ndarray] = []
        read: list[np.ndarray] = []
        for _ in range(wait * samples):
            sample = tracker.measure(plant.time, plant.tip)
            if sample is not None:
                got.append(sample)
                read.append(sensor.measure(plant.time, plant.q, plant.qd)[0])
                if len(got) == samples:
                    break
            plant.step(hold)
        if len(got) < samples:  # pragma: no cover - wait covers the rate and the latency
            raise CalibrationError(f"the tracker gave {len(got)} of {samples} readings at pose {k}")
        readings[k] = np.mean(read, axis=0)
        seen[k], q_true[k], tips[k] = np.mean(got, axis=0), plant.q, plant.tip
    return Measurements(targets=targets, readings=readings, tracker=seen, q_true=q_true, tip_true=tips)
