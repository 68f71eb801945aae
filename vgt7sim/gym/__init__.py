"""Gymnasium environments on vgt7sim's closed loop (the ``gym`` extra: ``pip install 'vgt7sim[gym]'``).

Importing this package registers the environments with Gymnasium::

    import gymnasium as gym
    import vgt7sim.gym  # noqa: F401 - registers the ids

    env = gym.make("vgt7sim/TrackResidual-v0")            # a residual on dob-hw, Case 2 with forces, industrial
    envs = gym.make_vec("vgt7sim/TrackResidual-v0", num_envs=8, threads=2)  # TrackVecEnv: one compiled call a step

Every id takes :class:`TrackEnv`'s arguments as keywords (``gym.make(id, hardware="budget", mismatch=...)``);
``make_vec`` builds :class:`TrackVecEnv` (``vectorization_mode="sync"`` still gives Gymnasium's own).
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError("vgt7sim.gym needs gymnasium >= 1.0: pip install 'vgt7sim[gym]'") from exc

from vgt7sim.gym.env import LAYOUT, OBSERVATION_SIZE, UNLIMITED_BOUND, TrackEnv
from vgt7sim.gym.vector import TrackVecEnv
from vgt7sim.tasks.registry import MAIN_JOB_TASKS

#: The registered ids and their keywords (each a :class:`TrackEnv`).
ENVIRONMENTS: dict[str, dict[str, object]] = {
    # the actuator forces as the action: Case 2 with its forces, counted by the industrial encoders
    "vgt7sim/Track-v0": {"case": 2, "forces": True, "hardware": "industrial"},
    # a residual on dob-hw's force, same task and hardware
    "vgt7sim/TrackResidual-v0": {"case": 2, "forces": True, "hardware": "industrial", "residual": "dob-hw"},
    # the residual with a fresh robot at each reset: leg and end-effector masses, friction and a tool payload
    "vgt7sim/TrackMismatch-v0": {"case": 2, "forces": True, "hardware": "industrial", "residual": "dob-hw",
                                 "mismatch": {"leg_mass": ("normal", 0.0, 10.0),
                                              "end_effector_mass": ("normal", 0.0, 10.0),
                                              "friction": ("normal", 0.0, 20.0),
                                              "payload_mass": ("uniform", 0.0, 0.5)}},
}

# each task of the main job: a residual on dob-hw along its path, with its forces (vgt7sim/<Task>Residual-v0)
ENVIRONMENTS.update({f"vgt7sim/{_task.title().replace('-', '').replace('_', '')}Residual-v0":
                     {"task": _task, "forces": True, "hardware": "industrial", "residual": "dob-hw"}
                     for _task in MAIN_JOB_TASKS})

for _id, _kwargs in ENVIRONMENTS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="vgt7sim.gym.env:TrackEnv",
                           vector_entry_point="vgt7sim.gym.vector:TrackVecEnv", kwargs=_kwargs)

__all__ = ["ENVIRONMENTS", "LAYOUT", "OBSERVATION_SIZE", "UNLIMITED_BOUND", "TrackEnv", "TrackVecEnv"]
