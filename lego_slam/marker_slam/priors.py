"""Prior residuals of the bundle adjustment: common height, upright markers, wall planes, distances.

The relative-pose (motion) prior lives in :mod:`.relpose`.

A mixin of :class:`.bundle._Problem`: each prior adds rows to the residual
vector and their analytic Jacobian entries (see :mod:`.bundle` for the
formulas and :class:`.bundle.BundleConfig` for the settings).
"""

from __future__ import annotations

import numpy as np

from .lie import left_jacobian
from .lie import skew as _skew
from .relpose import RelativePoseTerms


class PriorTerms(RelativePoseTerms):
    """Rows, residuals and Jacobian values of the priors (needs the attributes set by ``_Problem``)."""

    def _prior_pattern(self, row):
        """Row/column indices of the prior entries, starting at residual row ``row``; returns the row count."""
        pr, pcol = [], []
        mfree = self.mcol[self.free]
        if self.opts.common_height:
            for c0 in mfree:
                pr += [row] * 3
                pcol += list(c0 + 3 + np.arange(3))
                row += 1
        if self.opts.vertical:
            for c0 in mfree:
                for _ in range(2):
                    pr += [row] * 3
                    pcol += list(c0 + np.arange(3))
                    row += 1
        node = {int(i): k for k, i in enumerate(self.ids)}
        self.plane_members = []  # (node, plane)
        for p, (_, _, members) in enumerate(self.opts.planes):
            th, dc = self.pcol0 + 2 * p, self.pcol0 + 2 * p + 1
            for i in members:
                k = node.get(int(i))
                if k is None:
                    continue
                self.plane_members.append((k, p))
                c0 = self.mcol[k]
                mine = list(c0 + np.arange(3)) if c0 >= 0 else []
                for _ in range(3):
                    pr += [row] * (len(mine) + 1)
                    pcol += mine + [th]
                    row += 1
                mine = list(c0 + 3 + np.arange(3)) if c0 >= 0 else []
                pr += [row] * (len(mine) + 2)
                pcol += mine + [th, dc]
                row += 1
        self.dist = []  # (camera a, camera b, d, sigma)
        for fa, fb, d, sg in self.opts.distances:
            ca, cb = self.cam_of[int(fa)], self.cam_of[int(fb)]
            if ca < 0 or cb < 0 or ca == cb:
                continue
            self.dist.append((int(ca), int(cb), float(d), float(sg)))
            pr += [row] * 12
            pcol += list(6 * ca + np.arange(6)) + list(6 * cb + np.arange(6))
            row += 1
        row = self._rel_pattern(row, pr, pcol)
        self.prow, self.pcol = np.array(pr, int), np.array(pcol, int)
        return row

    def _planes(self, x):
        q = x[self.pcol0 : self.pcol0 + 2 * len(self.n0)].reshape(-1, 2)
        u = self.up
        c, sn = np.cos(q[:, :1]), np.sin(q[:, :1])
        n = c * self.n0 + sn * np.cross(u, self.n0) + (1 - c) * (self.n0 @ u)[:, None] * u
        return n, q[:, 1]

    def _prior_res(self, Rm, tm, x):
        out = []
        fr = self.free
        if self.opts.common_height:
            out.append((tm[fr] @ self.up - self.h0) / self.opts.sigma_height)
        if self.opts.vertical:
            ez = Rm[fr, :, 2] @ self.up
            ex = Rm[fr, :, 0] @ self.up
            out.append((np.column_stack([ez, ex]) / self.opts.sigma_vertical).ravel())
        if self.plane_members:
            n, d = self._planes(x)
            k = np.array([m[0] for m in self.plane_members])
            p = np.array([m[1] for m in self.plane_members])
            rn = Rm[k, :, 2] - n[p]
            rd = (n[p] * tm[k]).sum(1) - d[p]
            out.append((np.column_stack([rn, rd]) / self.opts.sigma_plane).ravel())
        if self.dist:
            _, Rc, tc, _, _, _ = self.unpack(x)
            C = -np.einsum("cji,cj->ci", Rc, tc)
            a, b, d, sg = (np.array(v) for v in zip(*self.dist))
            out.append((np.linalg.norm(C[b.astype(int)] - C[a.astype(int)], axis=1) - d) / sg)
        out.append(self._rel_res(x))
        return np.concatenate(out) if out else np.zeros(0)

    def _prior_jac(self, x, phic, Rc, phim, Rm, tm):
        """Jacobian values of the prior rows, in the order of :meth:`_prior_pattern`."""
        vals = []
        fr = self.free
        if self.opts.common_height:
            vals.append(np.tile(self.up / self.opts.sigma_height, len(fr)))
        if self.opts.vertical:
            Jl = left_jacobian(phim[fr])
            for k in range(len(fr)):
                for col in (2, 0):
                    e = Rm[fr[k], :, col]
                    vals.append(self.up @ (-_skew(e) @ Jl[k]) / self.opts.sigma_vertical)
        if self.plane_members:
            n, _ = self._planes(x)
            sg = self.opts.sigma_plane
            for k, p in self.plane_members:
                dn = np.cross(self.up, n[p])  # ∂n/∂θ
                free = self.mcol[k] >= 0
                Jl = left_jacobian(phim[k][None])[0]
                dphi = (-_skew(Rm[k, :, 2]) @ Jl) / sg
                for a in range(3):
                    vals.append(np.concatenate([dphi[a] if free else [], [-dn[a] / sg]]))
                vals.append(np.concatenate([n[p] / sg if free else [], [dn @ tm[k] / sg, -1.0 / sg]]))
        if self.dist:
            _, Rc, tc, _, _, _ = self.unpack(x)
            C = -np.einsum("cji,cj->ci", Rc, tc)
            Jlc = left_jacobian(phic)
            for a, b, _, sg in self.dist:
                u = C[b] - C[a]
                u = u / max(np.linalg.norm(u), 1e-12)
                blocks_ab = []
                for c, sign in ((a, -1.0), (b, 1.0)):
                    dphi = -Rc[c].T @ _skew(tc[c]) @ Jlc[c]
                    dt = -Rc[c].T
                    blocks_ab.append(sign * np.concatenate([u @ dphi, u @ dt]) / sg)
                vals.append(np.concatenate(blocks_ab))
        return vals + self._rel_jac(x)
