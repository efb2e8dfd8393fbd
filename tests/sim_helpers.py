"""Shared pieces of the simulator tests."""

from __future__ import annotations

import numpy as np

def moller_trumbore(origins, directions, v0, v1, v2):
    """Closest hit (t [N], face [N]; inf / -1 on a miss) of rays [N, 3] against triangles [F, 3]."""
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(directions[:, None, :], e2[None])
    det = np.einsum("fk,nfk->nf", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origins[:, None, :] - v0[None]
    u = np.einsum("nfk,nfk->nf", s, p) * inv
    q = np.cross(s, e1[None])
    v = np.einsum("nk,nfk->nf", directions, q) * inv
    t = np.einsum("fk,nfk->nf", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    t = np.where(hit, t, np.inf)
    face = np.argmin(t, axis=1)
    best = t[np.arange(len(t)), face]
    return best, np.where(np.isfinite(best), face, -1)
