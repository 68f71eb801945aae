"""MuJoCo's own warnings, counted instead of printed: MuJoCo would print each one and append it to a MUJOCO_LOG.TXT in
the user's working directory; here they are counted, and a :class:`~vgt7sim.DivergenceError` names the ones of its
run in one short clause (:func:`mujoco_messages_since`). Installed once, on import."""

from __future__ import annotations

import collections
import re

import mujoco

#: MuJoCo's own warning messages since this module was imported, by text (MuJoCo would print each one and
#: append it to a MUJOCO_LOG.TXT in the user's working directory; here they are counted instead, and a
#: DivergenceError names the ones of its run in one short clause).
MUJOCO_MESSAGES: collections.Counter[str] = collections.Counter()


def _on_mujoco_warning(message: str) -> None:
    # "Time = 0.1234." ends many messages: strip it, so repeats of one warning count as one text
    MUJOCO_MESSAGES[re.sub(r"\s*Time = [-+0-9.e]+\.?$", "", str(message).strip())] += 1


mujoco.set_mju_user_warning(_on_mujoco_warning)


def mujoco_messages_since(before: collections.Counter[str]) -> str:
    """The MuJoCo warnings counted since the snapshot ``before``, as one short clause ('' if none)."""
    new = MUJOCO_MESSAGES - before
    if not new:
        return ""
    parts = [f"'{text[:70]}' x{n}" for text, n in new.most_common(2)]
    more = f" and {len(new) - 2} other kinds" if len(new) > 2 else ""
    return "; MuJoCo said " + ", ".join(parts) + more

WARNING_NAMES = {int(k): v for k, v in {
    mujoco.mjtWarning.mjWARN_BADQACC: "bad qacc (MuJoCo instability)",
    mujoco.mjtWarning.mjWARN_BADQVEL: "bad qvel",
    mujoco.mjtWarning.mjWARN_BADQPOS: "bad qpos",
    mujoco.mjtWarning.mjWARN_BADCTRL: "bad ctrl",
    mujoco.mjtWarning.mjWARN_CONTACTFULL: "contact buffer full",
    mujoco.mjtWarning.mjWARN_CNSTRFULL: "constraint buffer full",
    mujoco.mjtWarning.mjWARN_INERTIA: "inertia matrix too close to singular",
}.items()}
