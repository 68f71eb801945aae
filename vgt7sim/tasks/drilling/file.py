"""A drilling task from the ``[task]`` table of a TOML file (``kind = "drilling"``)::

    [task]
    kind = "drilling"
    entry = [0.0, 0.0, 0.60]          # [m]
    axis = [0.12, 0.12, 0.985]        # unit vector (or tilt_deg and azimuth_deg)
    feed_rate = 1.0e-3                # [m/s] ... every scalar field of DrillingTask, in SI units
    [[task.layers]]
    name = "cortical"
    thickness = 1.5e-3                # [m]
    thrust_coefficient = 2.0e4        # [N/(m/s)]

The shipped file, ``vgt7sim/tasks/data/drilling.toml``, has every key with its unit.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

from vgt7sim.files import TomlTable
from vgt7sim.planning.tool_axis import axis_from_tilt
from vgt7sim.tasks.drilling.task import DrillingTask, Layer

_SCALARS = [f.name for f in fields(DrillingTask) if f.init and f.name not in ("layers", "axis", "entry", "name", "case",
                                                                             "stop_on_breakthrough")]
KEYS = {"kind", "name", "case", "entry", "axis", "tilt_deg", "azimuth_deg", "layers", "stop_on_breakthrough",
        *_SCALARS}


def from_table(table: TomlTable, path: Path) -> DrillingTask:
    """The task of a file's ``[task]`` table (its name defaults to the file's stem).

    Raises:
        TaskFileError: a key that is not one of :data:`KEYS`, a value of the wrong type or out of range.
    """
    table.check_keys(KEYS)
    kw: dict = {"name": table.string("name", path.stem), "case": table.integer("case", 2, lower=1, upper=2)}
    for key in _SCALARS:
        if key in table:
            kw[key] = table.number(key)
    if "stop_on_breakthrough" in table:
        kw["stop_on_breakthrough"] = table.boolean("stop_on_breakthrough")
    for key in ("entry", "axis"):
        if key in table:
            kw[key] = table.vector(key, 3)
    if "axis" in table and ("tilt_deg" in table or "azimuth_deg" in table):
        raise table.fail("gives the axis both as axis = [x, y, z] and as tilt_deg and azimuth_deg; give one")
    if "tilt_deg" in table or "azimuth_deg" in table:
        tilt = table.number("tilt_deg", 0.0, lower=0.0, upper=90.0)
        azimuth = table.number("azimuth_deg", 0.0, lower=-360.0, upper=360.0)
        kw["axis"] = tuple(float(x) for x in axis_from_tilt(math.radians(tilt), math.radians(azimuth)))
    if "layers" in table:
        layers = []
        for i, t in enumerate(table.tables("layers")):
            t.check_keys({"name", "thickness", "thrust_coefficient"})
            layers.append(Layer(name=t.string("name", f"layer {i}"), thickness=t.number("thickness", positive=True),
                                thrust_coefficient=t.number("thrust_coefficient", lower=0.0)))
        kw["layers"] = tuple(layers)
    return replace(DrillingTask(), **kw)
