"""Which faces of a catalog model lie on a closed, outward-wound surface, so the gl
renderer may cull them when seen from behind.

Why: the catalog's meshes are not closed as a whole (open covers, single-sided leaves and
cards), so their faces were never culled; but a large share of their triangles (~45% at
the default level of detail, measured over the 177 mapped models) are on connected
pieces that are watertight and consistently wound with the normals out (a chair leg, a
drawer box). Seen from outside such a surface, each of its back faces is hidden behind one
of its front faces, so culling them changes no pixel and spares llvmpipe their setup and
shading (``benchmarks/README.md``, "Catalog models' level of detail").

A piece counts as closed when, after merging coincident vertices, every edge of it is used
by exactly two of its faces in opposite directions and its signed volume is positive
(beyond rounding); anything else (an open edge, a non-manifold one, flipped winding, an
inside-out or flat shell) keeps its faces unculled.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

MIN_VOLUME_FRACTION = 1e-6
"""A closed piece must enclose more than this fraction of its area to the power 3/2 (a
cube encloses 0.07 of it): a two-sided card (two coincident sheets of opposite winding) is
closed but flat, its volume's sign is rounding, so it is not trusted to be wound outward."""

_CORNERS = 3


def _merged_ids(pos: np.ndarray, groups: np.ndarray | None) -> np.ndarray:
    """(V,) int64: one id per distinct position within a group (a lexicographic sort,
    several times faster than ``np.unique(axis=0)``)."""
    keys = pos if groups is None else np.column_stack([groups.astype(np.float64), pos])
    order = np.lexsort(keys.T[::-1])
    ranked = keys[order]
    new = np.r_[True, (ranked[1:] != ranked[:-1]).any(axis=1)]
    ids = np.empty(len(pos), np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids


def closed_faces(positions: np.ndarray, faces: np.ndarray, groups: np.ndarray | None = None) -> np.ndarray:
    """(F,) bool: face f is on a closed, consistently and outward wound piece of the mesh
    (pieces are the faces connected through shared edges, vertices merged by position).

    ``groups``: (V,) labels; vertices merge only within one label, so one call does several
    meshes apart (a model's parts: one call a model, not one a part, as the fixed cost of
    a call is most of the cost at the default level of detail)."""
    n = len(faces)
    out = np.zeros(n, bool)
    if not n:
        return out
    pos = np.ascontiguousarray(positions, np.float64)
    f = _merged_ids(pos, groups)[faces].astype(np.int64)
    # a face with a repeated merged vertex has no area: it draws nothing and joins no piece
    good = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    idx = np.flatnonzero(good)
    if not len(idx):
        return out
    g = f[idx]
    nv = int(g.max()) + 1
    a = g.reshape(-1)
    b = g[:, [1, 2, 0]].reshape(-1)
    owner = np.repeat(np.arange(len(idx)), _CORNERS)
    # closed: each undirected edge used exactly twice, once in each direction
    undirected = np.minimum(a, b) * nv + np.maximum(a, b)
    order = np.argsort(undirected, kind="stable")
    ranked = undirected[order]
    starts = np.flatnonzero(np.r_[True, ranked[1:] != ranked[:-1]])
    counts = np.diff(np.r_[starts, len(ranked)])
    forward = (a < b)[order]
    pair_ok = (counts == 2) & (forward[starts] != forward[np.minimum(starts + 1, len(ranked) - 1)])
    edge_ok = np.empty(len(ranked), bool)
    edge_ok[order] = np.repeat(pair_ok, counts)
    face_ok = edge_ok.reshape(-1, _CORNERS).all(axis=1)
    # pieces: faces joined through an undirected edge (each face linked to the next on it)
    same = ranked[1:] == ranked[:-1]
    u, v = owner[order][:-1][same], owner[order][1:][same]
    m = len(idx)
    graph = coo_matrix((np.ones(len(u), np.int8), (u, v)), shape=(m, m))
    k, label = connected_components(graph, directed=False)
    closed = np.bincount(label, weights=(~face_ok).astype(np.float64), minlength=k) == 0
    p = pos[faces[idx]]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    volume = np.bincount(label, weights=np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6.0,
                         minlength=k)
    area = np.bincount(label, weights=0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross)), minlength=k)
    closed &= volume > MIN_VOLUME_FRACTION * area**1.5
    out[idx] = closed[label]
    return out
