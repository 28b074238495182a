"""The closed-loop RTS smoother (host.estimators.smoother) is the textbook fixed-interval RTS
smoother of the same linear-Gaussian problem: the error-state/feedback bookkeeping (corrections
dx_k applied to the stored nominal state, prior error 0 after feedback, segments restarting at
resets) must give the same smoothed states and covariances as the open-loop
x̂ˢ_k = x̂⁺_k + A_k·(x̂ˢ_{k+1} − x̂⁻_{k+1}),
Pˢ_k = P⁺_k + A_k·(Pˢ_{k+1} − P⁻_{k+1})·A_kᵀ,
A_k = P⁺_k·Φ_{k+1}ᵀ·(P⁻_{k+1})⁻¹, with P⁻ built from the stored Φ/Q between every stored row
(not only between measurement epochs)."""

from __future__ import annotations

import numpy as np
import pytest

from host.estimators import ekf
from host.estimators.smoother import rts_smooth


def _problem(seed: int, n: int, reset_at: int | None):
    """A linear 16-state system with the navigator's structure: Φ from transition_fast with a
    varying specific force, Q from process_noise, GPS position+velocity every 10th row."""
    from host.estimators.model import EstimationModel

    rng = np.random.default_rng(seed)
    model = EstimationModel.load("thesis")
    h = ekf.gps_measurement(0.0, True, True)
    r = np.diag([7.3 ** 2] * 3 + [0.1 ** 2] * 3)
    p0 = ekf.initial_covariance(model, 7.3, 0.2, 0.03, 0.2, np.eye(3))
    rows = []
    x_hat = np.zeros(ekf.N_STATES)
    p = p0
    truth = rng.multivariate_normal(np.zeros(ekf.N_STATES), p0)
    for k in range(n):
        if k == 0 or k == reset_at:
            # segment start: a fresh prior (as after initialisation / a reset to a fix)
            if k:
                truth = rng.multivariate_normal(np.zeros(ekf.N_STATES), p0)
            x_hat, p = np.zeros(ekf.N_STATES), p0.copy()
            rows.append(dict(phi=None, qd=None, x_prior=None, x_post=x_hat.copy(), p_post=p.copy(),
                             dx=None))
            continue
        c = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        f = np.array([0.0, 0.0, -9.81]) + rng.normal(0.0, 1.5, 3)
        phi = ekf.transition_fast(c, f, 0.1)
        qd = ekf.process_noise(c, rng.normal(0.0, 0.2, 3), 0.1, model, float(np.linalg.norm(f)) - 9.0)
        truth = phi @ truth + rng.multivariate_normal(np.zeros(ekf.N_STATES), qd)
        x_prior = phi @ x_hat
        p_prior = ekf.predict(p, phi, qd)
        dx = None
        x_post, p_post = x_prior, p_prior
        if k % 10 == 0:
            z = h @ truth + rng.multivariate_normal(np.zeros(6), r)
            # the navigator's sign convention: y = h(x̂) − z, correction dx, new = old − dx
            dx, p_post, _ = ekf.update(p_prior, h @ x_prior - z, h, r)
            x_post = x_prior - dx
        rows.append(dict(phi=phi, qd=qd, x_prior=x_prior, x_post=x_post, p_post=p_post, dx=dx))
        x_hat, p = x_post, p_post
    return rows


def _textbook(rows):
    """Open-loop RTS per segment."""
    n = len(rows)
    xs = [r["x_post"].copy() for r in rows]
    ps = [r["p_post"].copy() for r in rows]
    for k in range(n - 2, -1, -1):
        nxt = rows[k + 1]
        if nxt["phi"] is None:
            continue                                   # segment end: smoothed = filtered
        p_prior = ekf.predict(rows[k]["p_post"], nxt["phi"], nxt["qd"])
        a = rows[k]["p_post"] @ nxt["phi"].T @ np.linalg.inv(p_prior)
        xs[k] = rows[k]["x_post"] + a @ (xs[k + 1] - nxt["x_prior"])
        ps[k] = rows[k]["p_post"] + a @ (ps[k + 1] - p_prior) @ a.T
    return xs, ps


@pytest.mark.parametrize("seed,reset_at", [(1, None), (2, 137), (3, 61)])
def test_closed_loop_rts_equals_textbook_rts(seed, reset_at):
    rows = _problem(seed, 240, reset_at)
    n = len(rows)
    # closed loop: the stored "nominal" is the filtered estimate (a linear system, so
    # mechanising the nominal is x ↦ Φx); the smoother subtracts the smoothed error
    pos = [r["x_post"][0:3] for r in rows]
    vel = [r["x_post"][3:6] for r in rows]
    mats = [np.eye(3)] * n
    out_pos, out_vel, _, out_p = rts_smooth([True] * n, pos, vel, mats,
                                            [r["p_post"] for r in rows],
                                            [r["phi"] for r in rows], [r["qd"] for r in rows],
                                            [r["dx"] for r in rows])
    xs, ps = _textbook(rows)
    for k in range(n):
        np.testing.assert_allclose(out_pos[k], xs[k][0:3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(out_vel[k], xs[k][3:6], atol=1e-8, rtol=0)
        np.testing.assert_allclose(out_p[k], ps[k], atol=1e-9, rtol=1e-6)
    # and the smoother really smooths: its position variance is below the filter's mid-segment
    mid = n // 3
    assert np.trace(out_p[mid][:3, :3]) < 0.9 * np.trace(rows[mid]["p_post"][:3, :3])


def test_smoother_without_the_update_correction_is_wrong():
    """The test above can fail: dropping dx (treating updated rows as priors) changes the result."""
    rows = _problem(4, 120, None)
    n = len(rows)
    pos = [r["x_post"][0:3] for r in rows]
    vel = [r["x_post"][3:6] for r in rows]
    out_pos, *_ = rts_smooth([True] * n, pos, vel, [np.eye(3)] * n, [r["p_post"] for r in rows],
                             [r["phi"] for r in rows], [r["qd"] for r in rows], [None] * n)
    xs, _ = _textbook(rows)
    assert max(np.abs(out_pos[k] - xs[k][0:3]).max() for k in range(n)) > 0.1
