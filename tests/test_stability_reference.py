"""The stability analysis composed from the hardware parts' own linear models, held to the closed-form loop it had
before the parts linearised themselves (kept here as the reference): the same spectral radii on the combinations of
``experiments/stability_check.py``, joint by joint and coupled."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from vgt7sim.analysis.stability import analyze
from vgt7sim.lti import difference_blend, linear_map
from vgt7sim.model.dynamics import DynamicsModel
from vgt7sim.params import Params
from vgt7sim.sim.spec import make_controller

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import stability_check as sc


# ----------------------------------------------------------------------------- the former closed form (reference)
def sub_stepped_reference(tau: float, period: float, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    h = period / substeps
    lag = tau > 0
    n = 3 if lag else 2
    a, b = np.eye(n), np.zeros((n, 1))
    if lag:
        r = math.exp(-h / tau)
        a_s = np.array([[1.0, h, h * h], [0.0, 1.0, h], [0.0, 0.0, r]])
        b_s = np.array([[0.0], [0.0], [1.0 - r]])
    else:
        a_s = np.array([[1.0, h], [0.0, 1.0]])
        b_s = np.array([[h * h], [h]])
    for _ in range(substeps):
        a, b = a_s @ a, a_s @ b + b_s
    return a, b


def joint_reference(ctl, info, joint: int, period: float, plant) -> np.ndarray:
    """The closed loop's state matrix and the open loop broken at the controller's output (input: the command that
    enters the hardware, output: the controller's command), for one joint (the plant's states first: ``[q, v]`` or
    ``[q, v, f]``). ``plant``: the joint's ``(A, B)`` (default: :func:`joint_plant`, the continuous joint)."""
    ap, bp = plant
    npl = ap.shape[0]
    dly = int(info.delay_periods)
    kind = info.velocity
    beta = difference_blend(info.velocity_cutoff_hz, period) if kind == "filtered" else 1.0
    ns = 0 if kind == "true" else 2  # the last measured q and the last estimate
    nc = ctl.states
    n = npl + dly + ns + nc

    def parts(s: np.ndarray):
        xp, buf, xs, xc = s[:npl], s[npl:npl + dly], s[npl + dly:npl + dly + ns], s[npl + dly + ns:]
        q = xp[0]
        if kind == "true":
            v = xp[1]
        else:
            v = (1.0 - beta) * xs[1] + beta * (q - xs[0]) / period
        y = np.array([q, v])
        u = float((ctl.C @ xc + ctl.D @ y)[0])
        return xp, buf, xc, y, u, (np.array([q, v]) if ns else np.zeros(0))

    def advance(s: np.ndarray, w: float):
        xp, buf, xc, y, u, xs_next = parts(s)
        a = buf[0] if dly else w
        buf_next = np.concatenate([buf[1:], [w]]) if dly else buf
        return np.concatenate([ap @ xp + bp[:, 0] * a, buf_next, xs_next, ctl.A @ xc + ctl.B @ y]), u

    def closed(s: np.ndarray, _y: np.ndarray):
        _, _, _, _, u, _ = parts(s)
        return advance(s, u)[0], np.zeros(1)

    a_cl = linear_map(closed, n, 1).A
    return a_cl


def coupled_reference(controllers, velocity_used, info, period: float, substeps: int, friction: np.ndarray,
                      compensation: np.ndarray) -> np.ndarray:
    """The closed loop of all seven joints at once, coupled through the legs' viscous friction: the state matrix.

    Each joint's controller is ``controllers[j]`` (input its measured ``[q, q-dot]``, output its commanded
    acceleration); its force also carries the friction compensation ``compensation @ v_used``, ``v_used`` the
    velocity it evaluates C at (``velocity_used[j] = (Cv, Dv)``: ``v_used = Cv x + Dv y``). The command passes the
    delay and the lag joint by joint; the plant integrates ``v' = f - friction @ v`` in sub-steps, the friction
    implicitly, as MuJoCo does (``friction = M^-1 C_f`` in acceleration units).
    """
    n_j = 7
    tau = np.asarray(info.lag_time_constant, dtype=float)
    lag = tau > 0
    h = period / substeps
    r = np.where(lag, np.exp(-h / np.where(lag, tau, 1.0)), 0.0)
    k_imp = np.linalg.inv(np.eye(n_j) + h * friction)
    dly = int(info.delay_periods)
    kind = info.velocity
    beta = difference_blend(info.velocity_cutoff_hz, period) if kind == "filtered" else 1.0
    ns = 0 if kind == "true" else 2
    nc = [c.states for c in controllers]
    offs = np.cumsum([0, *nc])
    n_plant, n_buf, n_sens = 3 * n_j, dly * n_j, ns * n_j
    n = n_plant + n_buf + n_sens + int(offs[-1])

    # the step of every state at once: the columns of the identity, propagated (the map is linear)
    s = np.eye(n)
    m = n
    q, v, f = s[:n_j], s[n_j:2 * n_j], s[2 * n_j:3 * n_j]
    buf = s[n_plant:n_plant + n_buf].reshape(dly, n_j, m) if dly else None
    sens = s[n_plant + n_buf:n_plant + n_buf + n_sens].reshape(ns, n_j, m) if ns else None
    xc = s[n_plant + n_buf + n_sens:]
    vm = v if kind == "true" else (1.0 - beta) * sens[1] + beta * (q - sens[0]) / period
    u, vu, xc_next = np.zeros((n_j, m)), np.zeros((n_j, m)), []
    for j, c in enumerate(controllers):
        x = xc[offs[j]:offs[j + 1]]
        y = np.vstack([q[j], vm[j]])
        u[j] = (c.C @ x + c.D @ y)[0]
        cv, dv = velocity_used[j]
        vu[j] = cv @ x + dv @ y
        xc_next.append(c.A @ x + c.B @ y)
    cmd = u + compensation @ vu
    a = buf[0] if dly else cmd
    lag_col, r_col = lag[:, None], r[:, None]
    for _ in range(substeps):
        force = np.where(lag_col, f, a)
        v = k_imp @ (v + h * force)
        q = q + h * v
        f = np.where(lag_col, a + (f - a) * r_col, 0.0)
    rows = [q, v, f]
    if dly:
        rows.append(np.concatenate([buf[1:], cmd[None]]).reshape(dly * n_j, m))
    if ns:
        rows += [s[:n_j], vm]  # the last measured q, the last estimate
    rows += xc_next
    return np.vstack(rows)


def _radius(a: np.ndarray) -> float:
    return float(np.abs(np.linalg.eigvals(a)).max())


COMBINATIONS = [(c, h) for c in sc.CONTROLLERS for h in sc.HARDWARE] + sc.EXTRA


@pytest.mark.parametrize(("ctl", "hw"), COMBINATIONS, ids=[f"{c[0]}-{h[0]}" for c, h in COMBINATIONS])
def test_the_composed_analysis_equals_the_closed_form_one(ctl, hw) -> None:
    spec = sc.spec_of(ctl, hw, 4.0)
    report = analyze(spec)
    res = spec.validate()
    info = res.hardware.info()
    model = DynamicsModel(Params.nominal(), spec.body_set)
    c = make_controller(spec, model, np.random.default_rng(0))
    substeps, period = spec.settings.substeps, spec.settings.control_period
    inv = np.linalg.inv(model.terms(Params.nominal().q_home, np.zeros(7), check=False).mass_matrix)
    friction = inv @ np.diag([Params.nominal().friction] * 6 + [0.0])
    used = getattr(c, "linear_velocity_used", None)
    for variant, fn in c.linear_variants().items():
        lins = [fn(j) for j in range(7)]
        for j in range(7):
            plant = sub_stepped_reference(float(info.lag_time_constant[j]), period, substeps)
            got = next(x for x in report.joints if x.joint == j and x.variant == variant)
            assert got.spectral_radius == pytest.approx(_radius(joint_reference(lins[j], info, j, period, plant)),
                                                        rel=0, abs=1e-9)
        vel = [used(j) if callable(used) else (np.zeros(lins[j].states), np.array([0.0, 1.0])) for j in range(7)]
        want = _radius(coupled_reference(lins, vel, info, period, substeps, friction, friction))
        assert report.coupled[variant][0] == pytest.approx(want, rel=0, abs=1e-9)
