"""The DLS retarget's sole rows (:mod:`wmlabel.retarget.ik`): every sole capsule end point below the floor
(z = 0, world frame, metres) and a contact foot's lowest point, with their z Jacobians."""

from __future__ import annotations

import mujoco
import numpy as np

from wmlabel.retarget.quality import sole_points_local


class SoleRows:
    """Sole-point rows: every sole capsule end point below z = 0, and a contact foot's lowest point
    (held at z = 0 with the foot's contact weight)."""

    def __init__(self, profile, m, weight: float):
        soles = sole_points_local(profile)
        self.ids = np.array([m.body(profile.feet[s].body).id for s in ("left", "right")])
        self.local = np.stack([soles[s][0] for s in ("left", "right")])  # (2, n, 3), same count per foot
        self.radius = np.array([[soles[s][1]] for s in ("left", "right")])
        self.weight = float(weight)
        self.jac = np.zeros((3, m.nv))

    def rows(self, d, contact: np.ndarray):
        """(points (R,) as flat indices foot·n + point, residuals (R,), row weights (R,)) at the current
        kinematics."""
        R = d.xmat[self.ids]  # (2, 9)
        zs = (d.xpos[self.ids, 2:3] + np.einsum("fnj,fj->fn", self.local, R[:, 6:9]) - self.radius).reshape(-1)
        w = (zs < 0.0).astype(float)
        n = self.local.shape[1]
        low = zs[:n].argmin(), n + zs[n:].argmin()
        w[low[0]] = max(w[low[0]], contact[0])
        w[low[1]] = max(w[low[1]], contact[1])
        pts = np.flatnonzero(w)
        return pts, -zs[pts], self.weight * w[pts]

    def jacobian(self, m, d, pts, S=None) -> np.ndarray:
        """(R, nv) Jacobian of the sole points' z. With the feet's body Jacobians in ``S`` (rows filled by
        ``mj_jacBody``), J_z(point) = J_z(body) + (ω × r)_z = J_z + r_y J_ωx − r_x J_ωy, r = point − body origin
        (world); otherwise one ``mj_jac`` per point."""
        n = self.local.shape[1]
        k, i = pts // n, pts % n
        if S is not None and S.foot_jac_rows is not None:
            pr, rr = S.foot_jac_rows
            R = d.xmat[self.ids].reshape(2, 3, 3)[k]  # (R, 3, 3)
            loc = self.local[k, i]
            r_x = np.einsum("pj,pj->p", R[:, 0], loc)[:, None]
            r_y = np.einsum("pj,pj->p", R[:, 1], loc)[:, None]
            rows = rr[k]
            return S.J[pr[k]] + r_y * S.J[rows] - r_x * S.J[rows + 1]
        Jf = np.empty((len(pts), m.nv))
        for r, (kk, nn) in enumerate(zip(k, i)):
            b = self.ids[kk]
            mujoco.mj_jac(m, d, self.jac, None, d.xpos[b] + d.xmat[b].reshape(3, 3) @ self.local[kk, nn], b)
            Jf[r] = self.jac[2]
        return Jf
