"""Tip paths from users' files: a CSV of time and tip position, or a TOML of waypoints with a time scaling.

CSV (``.csv``): a header line naming the columns ``t, x, y, z`` (in any order), optionally with ``ax, ay, az``
(the tool axis to hold, a unit vector in {0} with a_z > 0; other columns are refused), then one sample per line:
time [s], strictly increasing, and the tip position in {0} [m]. At least 4 samples. The axis is held through the
cubic spline of the platform angles that hold it (:mod:`vgt7sim.planning.tool_axis`). The
path between samples is the cubic spline through them (``scipy.interpolate.CubicSpline``, not-a-knot), so the
planner gets continuous position, velocity and acceleration at any rate. A velocity jump between samples (the
acceleration implied by the change of the finite-difference velocity above ``max_acceleration``) is refused,
naming its time: a spline would smooth it into an acceleration the plant cannot follow.

TOML (``.toml``)::

    [path]
    scaling = "quintic"            # cubic (default), quintic or linear
    t0 = 0.0                       # start time [s] (default 0)
    waypoints = [[-0.04, -0.04, 0.58], [0.04, 0.0, 0.63]]   # tip positions in {0} [m], K >= 2
    durations = [2.0]              # [s], one per segment (K - 1)
    axis = [0.0, 0.0, 1.0]         # optional: a tool axis held all along (unit vector, a_z > 0)
    timing = "fit"                 # optional: on limited hardware, the fastest timing the drives allow (default
                                   # "fixed": the durations are the timing)

Both give a :class:`~vgt7sim.planning.paths.TipPath` for :func:`vgt7sim.planning.planner.plan`. Every error is a
:class:`~vgt7sim.errors.PathFileError` naming the file and what is wrong in it.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from vgt7sim.errors import PathFileError, Vgt7Error
from vgt7sim.files import TomlTable, read_text, read_toml
from vgt7sim.planning.paths import SCALINGS, PathSample, Waypoints, WithAxis, path_times
from vgt7sim.planning.tool_axis import axis_angles

#: the largest acceleration a sampled path may imply between samples [m/s^2] (a velocity jump beyond)
MAX_ACCELERATION = 10.0
#: the columns of a CSV path, and its optional axis columns
CSV_COLUMNS = ("t", "x", "y", "z")
AXIS_COLUMNS = ("ax", "ay", "az")
#: the keys of a TOML path's [path] table
TOML_KEYS = ("scaling", "t0", "waypoints", "durations", "axis", "timing")
#: what a TOML path's ``timing`` may say: its durations are the timing (``fixed``), or a first guess that a run on
#: limited hardware replaces by the fastest timing its drives allow (``fit``: :mod:`vgt7sim.planning.time_scaling`)
TIMINGS = ("fixed", "fit")


@dataclass(frozen=True)
class SampledPath:
    """A tip path through samples: the cubic spline (not-a-knot) through ``r`` at times ``t``.

    Attributes:
        t: sample times [s], strictly increasing, shape (N,), N >= 4.
        r: tip positions in {0} [m], shape (N, 3).
        max_acceleration: the velocity-jump limit [m/s^2] (see the module docstring).
        axis: the tool axis to hold at each sample (N, 3), unit vectors with a_z > 0, or None.
    """

    t: np.ndarray
    r: np.ndarray
    max_acceleration: float = MAX_ACCELERATION
    axis: np.ndarray | None = None
    _spline: CubicSpline = field(init=False, repr=False, compare=False)
    _angles: CubicSpline | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t, r = np.asarray(self.t, dtype=float), np.asarray(self.r, dtype=float)
        if t.ndim != 1 or r.shape != (t.size, 3) or t.size < 4:
            raise PathFileError(f"a sampled path needs N >= 4 times (N,) and positions (N, 3), got {t.shape} and {r.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
            i = int(np.flatnonzero(~(np.isfinite(t) & np.isfinite(r).all(axis=1)))[0])
            raise PathFileError(f"sample {i} of the path is not finite: t = {float(t[i])!r}, r = {r[i].tolist()}")
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            raise PathFileError(f"the path's times must increase strictly: t = {float(t[i])!r} s is followed by "
                                f"{float(t[i + 1])!r} s")
        if not (np.isfinite(self.max_acceleration) and self.max_acceleration > 0):
            raise PathFileError(f"max_acceleration must be a finite number > 0 [m/s^2], got {self.max_acceleration!r}")
        vel = np.diff(r, axis=0) / dt[:, None]                      # (N - 1, 3), one per interval
        acc = np.linalg.norm(np.diff(vel, axis=0), axis=1) / (0.5 * (dt[1:] + dt[:-1]))
        if np.any(acc > self.max_acceleration):
            i = int(np.argmax(acc > self.max_acceleration))
            raise PathFileError(
                f"the path's velocity jumps at t = {t[i + 1]:.6g} s: from {np.round(vel[i], 6).tolist()} to "
                f"{np.round(vel[i + 1], 6).tolist()} m/s between samples, an acceleration of {acc[i]:.4g} m/s^2 "
                f"(at most {self.max_acceleration:g} m/s^2 is taken for a smooth path)")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "r", r)
        object.__setattr__(self, "_spline", CubicSpline(t, r, axis=0))
        angles = None
        if self.axis is not None:
            ax = np.asarray(self.axis, dtype=float)
            if ax.shape != (t.size, 3):
                raise PathFileError(f"the path's axis must have shape ({t.size}, 3), got {ax.shape}")
            for i, a in enumerate(ax):
                try:
                    axis_angles(a)
                except Vgt7Error as exc:
                    raise PathFileError(f"the axis of sample {i} (t = {t[i]:.6g} s): {exc}") from None
            angles = CubicSpline(t, axis_angles(ax), axis=0)
        object.__setattr__(self, "_angles", angles)

    @property
    def t_span(self) -> tuple[float, float]:
        return (float(self.t[0]), float(self.t[-1]))

    def sample(self, t) -> PathSample:
        t = path_times(t)
        tc = np.clip(t, self.t[0], self.t[-1])
        inside = ((t >= self.t[0]) & (t <= self.t[-1]))[:, None]
        s, g = self._spline, self._angles
        extra = {}
        if g is not None:
            extra = {"angles": g(tc), "angles_d": np.where(inside, g(tc, 1), 0.0), "angles_dd": np.where(inside, g(tc, 2), 0.0)}
        return PathSample(t=t, r=s(tc), rd=np.where(inside, s(tc, 1), 0.0), rdd=np.where(inside, s(tc, 2), 0.0),
                                **extra)


def load_path(path: Path | str, *, max_acceleration: float = MAX_ACCELERATION) -> SampledPath | Waypoints | WithAxis:
    """The tip path of a ``.csv`` or ``.toml`` file (see the module docstring).

    Raises:
        PathFileError: a missing or unreadable file, one that is not UTF-8, another suffix, or a malformed path
            (named).
    """
    p = Path(path)
    if p.suffix.lower() not in (".csv", ".toml"):
        got = p.suffix or "no suffix"
        raise PathFileError(f"path file {p}: expected a .csv (t, x, y, z) or a .toml (waypoints), got {got!r}")
    if p.suffix.lower() == ".csv":
        text = read_text(p, what="path file", error=PathFileError)
        try:
            return _csv_path(text, max_acceleration)
        except Vgt7Error as exc:
            raise PathFileError(f"path file {p}: {exc}") from None
    doc = read_toml(p, what="path file", error=PathFileError)  # its messages name the file, the table and the key
    try:
        return _toml_path(doc)
    except PathFileError:
        raise
    except Vgt7Error as exc:
        raise PathFileError(f"path file {p}: {exc}") from None


def path_timing(path: Path | str) -> str:
    """What a path file says of its timing (:data:`TIMINGS`): a TOML file's ``timing``, ``fixed`` for a CSV."""
    p = Path(path)
    if p.suffix.lower() != ".toml":
        return "fixed"
    doc = read_toml(p, what="path file", error=PathFileError)
    return doc.table("path").string("timing", "fixed", choices=TIMINGS) if "path" in doc else "fixed"


def _csv_path(text: str, max_acceleration: float) -> SampledPath:
    rows = [row for row in csv.reader(text.splitlines()) if row and any(c.strip() for c in row)]
    if not rows:
        raise PathFileError("it is empty; expected a header line t, x, y, z and samples")
    header = [c.strip().lower() for c in rows[0]]
    if sorted(header) not in (sorted(CSV_COLUMNS), sorted(CSV_COLUMNS + AXIS_COLUMNS)):
        raise PathFileError(f"its header names the columns {header}; expected exactly {', '.join(CSV_COLUMNS)}, "
                            f"optionally with {', '.join(AXIS_COLUMNS)} (the tool axis)")
    data = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise PathFileError(f"line {line} has {len(row)} values, the header {len(header)}")
        try:
            data.append([float(c) for c in row])
        except ValueError:
            raise PathFileError(f"line {line} holds a value that is not a number: {row}") from None
    a = np.array(data, dtype=float).reshape(-1, len(header))
    cols = {name: a[:, header.index(name)] for name in header}
    axis = np.stack([cols[c] for c in AXIS_COLUMNS], axis=1) if "ax" in cols else None
    return SampledPath(t=cols["t"], r=np.stack((cols["x"], cols["y"], cols["z"]), axis=1), max_acceleration=max_acceleration,
                       axis=axis)


def _toml_path(doc: TomlTable) -> Waypoints | WithAxis:
    if "path" not in doc:
        raise doc.fail(f"expected one [path] table; found {sorted(doc.keys()) or 'nothing'}")
    doc.check_keys({"path"})
    table = doc.table("path")
    table.check_keys(TOML_KEYS)
    table.require("waypoints", "durations")
    table.string("timing", "fixed", choices=TIMINGS)
    scaling = table.string("scaling", "cubic", choices=SCALINGS)
    waypoints = table.get("waypoints")
    if not isinstance(waypoints, list):
        raise table.fail(f"waypoints must be a list of [x, y, z] lists [m], got {waypoints!r}")
    points = tuple(TomlTable({"w": w}, table.where, PathFileError, file=table.file).vector("w", 3) for w in waypoints)
    path = Waypoints(points=points, durations=table.vector("durations"), t0=table.number("t0", 0.0), scaling=scaling)
    if "axis" not in table:
        return path
    return WithAxis(path, table.vector("axis", 3))
