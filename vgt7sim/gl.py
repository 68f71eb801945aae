"""The one owner of the GL back end choice (``MUJOCO_GL``): MuJoCo reads it once, when it is first imported.

vgt7sim renders headless by default: when the user has not set ``MUJOCO_GL``, :func:`choose_default` (run by
``import vgt7sim``, before anything imports MuJoCo) sets ``egl`` (Mesa renders on the CPU). The user's own choice,
as it was at import, is :data:`USER_CHOICE`; ``vgt7sim view`` asks for a window instead (:func:`prefer_window`);
the CLI checks the value before MuJoCo would refuse it with a traceback (:func:`check`).
"""

from __future__ import annotations

import os
import sys

#: ``MUJOCO_GL`` as the user set it when vgt7sim was imported (None: not set, vgt7sim chose ``egl``).
USER_CHOICE: str | None = os.environ.get("MUJOCO_GL")
#: The offscreen back ends a render may fall back between.
OFFSCREEN = ("egl", "osmesa")
#: The values of MUJOCO_GL MuJoCo accepts on Linux (``mujoco/rendering/classic/gl_context.py``).
BACKENDS = ("egl", "osmesa", "glfw", "glx", "", "enable", "enabled", "on", "true", "1", "disable", "disabled", "off",
            "false", "0")


def choose_default() -> None:
    """Headless unless the user chose: ``MUJOCO_GL=egl`` when it is not set, and PyOpenGL's matching platform."""
    if USER_CHOICE is None:
        os.environ["MUJOCO_GL"] = "egl"
    if os.environ["MUJOCO_GL"].lower() in OFFSCREEN:  # PyOpenGL must load the matching platform
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"].lower())


def prefer_window() -> None:
    """A window (``glfw``) instead of vgt7sim's offscreen default, if the user chose nothing and MuJoCo is not yet
    loaded (for the interactive viewer)."""
    if USER_CHOICE is None and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "glfw"


def current() -> str:
    """``MUJOCO_GL`` now (lower case; '' when not set)."""
    return os.environ.get("MUJOCO_GL", "").strip().lower()


def check() -> str | None:
    """A one-line message if ``MUJOCO_GL`` holds a value MuJoCo does not know (None: it is fine)."""
    gl = current()
    if gl in BACKENDS:
        return None
    return (f"MUJOCO_GL={gl!r} is not a GL back end MuJoCo knows here; valid: "
            f"{', '.join(b for b in BACKENDS if b)} (or unset: vgt7sim then takes egl)")


def loaded_backend() -> str | None:
    """The GL back end MuJoCo loaded in this process (None: unknown)."""
    try:  # an internal module of mujoco's python bindings, absent from some builds: optional on purpose
        from mujoco.rendering.classic import gl_context
    except Exception:  # noqa: BLE001
        return None
    return getattr(gl_context, "_MUJOCO_GL", None) or "glfw"
