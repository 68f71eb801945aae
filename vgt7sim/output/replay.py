"""What the render, the viewer and the rerun export share when they replay a recorded run: which samples draw the
tip's trace and the desired path, where the recorded joints go in a model's ``qpos``, and the paths' colours (no
image library: neither mediapy nor PIL is imported here)."""

from __future__ import annotations

import numpy as np

from vgt7sim.sim.mjcf import JOINT_NAMES

#: Colours (RGBA) of the drawn paths: the desired one and the actual tip's trace.
DESIRED_RGBA = (0.10, 0.10, 0.10, 1.0)
TRACE_RGBA = (0.0, 0.85, 0.2, 1.0)


def trace_indices(k: int, segments: int) -> np.ndarray:
    """The recorded samples that draw the actual tip's trace up to sample ``k``: every stride-th, thinned to at most
    ``segments`` segments, always ending at ``k`` (the render, the viewer and the rerun export draw the same)."""
    stride = max(1, int(np.ceil((k + 1) / segments)))
    return np.unique(np.concatenate((np.arange(0, k + 1, stride), [k])))


def path_indices(n: int, segments: int) -> np.ndarray:
    """The samples (of ``n``) that draw the desired path in at most ``segments`` segments."""
    return np.unique(np.linspace(0, n - 1, segments + 1).astype(int))


def qpos_addresses(model) -> np.ndarray:
    """Where each of the 15 recorded joints (:data:`~vgt7sim.sim.mjcf.JOINT_NAMES` order) sits in ``model``'s qpos."""
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])
