"""``ray`` renderer: embree ray casting (embreex wheels) plus numba shading.

Why it exists: it needs no system libraries, so it is the fallback where EGL/Mesa is
missing, and an independent implementation of the same camera that tests compare
the ``gl`` backend against (``tests/test_render.py``). It is 3-6x slower than ``gl``
(benchmarks/README.md, "Rendering": bench_render.py, which also gives the agreement); embree holds
the GIL, so scale it with processes, not threads. Importing this module makes numba's
workqueue threading layer the process default unless NUMBA_THREADING_LAYER is set.

One ray per pixel centre. Ray directions are built with a unit component along the
optical axis, so embree's hit parameter is the z-depth itself; rays start on the near
plane, so surfaces closer than ``NEAR_M`` are skipped exactly as ``gl`` clips them.
Shading ports :mod:`shading`'s GLSL to numba line for line (same hash, same pattern
table), interpolating normals and colours with embree's barycentrics as the
rasteriser does.
"""

from __future__ import annotations

import math
import os

import numpy as np

from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural import shading as sh
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

# numba's workqueue layer, not OpenMP: docs/architecture.md, "Measured" (threading layers)
_USER_THREADING = "NUMBA_THREADING_LAYER" in os.environ
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")
import numba  # noqa: E402  (must follow the threading-layer default)

if not _USER_THREADING:
    numba.config.THREADING_LAYER = "workqueue"

_U32 = 0xFFFFFFFF  # int64 products wrap mod 2**64, so masking keeps exact uint32 arithmetic
_LIGHT = np.array(sh.LIGHT_DIR)
_SEAM_RGB = np.array(sh.SEAM_RGB)
_BACKGROUND = np.array(sh.BACKGROUND_RGB, np.uint8)
_PLAIN = Material.PLAIN  # unknown material ids shade as plain, as in the GLSL
_F = {name: k for k, name in enumerate(sh.PATTERN_FIELDS)}  # pattern table columns
(_CELL_X, _CELL_Y, _STAGGER, _TINT, _SEAM, _SEAM_FACTOR, _SEAM_ABS) = (
    _F[n]
    for n in ("cell_x", "cell_y", "stagger", "cell_tint", "seam_m", "seam_factor", "seam_absolute")
)
(_NOISE_FREQ, _NOISE_AMPL, _STRIPE_FREQ, _WOBBLE, _STRIPE_AMPL, _WEAVE) = (
    _F[n]
    for n in ("noise_freq", "noise_ampl", "stripe_freq", "stripe_wobble", "stripe_ampl", "weave")
)
(_ALBEDO, _SPECULAR, _SHEEN) = (_F[n] for n in ("albedo_scale", "specular", "sheen"))


@numba.njit(cache=True, inline="always")
def _hash2(ix, iy):
    """lowbias32 of (ix, iy) in [0, 1): the GLSL ``hash2`` bit for bit."""
    h = (((ix & _U32) * sh.HASH_MUL_X) & _U32) ^ (((iy & _U32) * sh.HASH_MUL_Y) & _U32)
    h ^= h >> 16
    h = (h * sh.HASH_MUL_1) & _U32
    h ^= h >> 15
    h = (h * sh.HASH_MUL_2) & _U32
    h ^= h >> 16
    return h * sh.HASH_TO_UNIT


@numba.njit(cache=True, inline="always")
def _vnoise(px, py):
    cx, cy = math.floor(px), math.floor(py)
    fx, fy = px - cx, py - cy
    wx, wy = fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy)
    ix, iy = np.int64(cx), np.int64(cy)
    a, b = _hash2(ix, iy), _hash2(ix + 1, iy)
    d, e = _hash2(ix, iy + 1), _hash2(ix + 1, iy + 1)
    lo = a + (b - a) * wx
    hi = d + (e - d) * wx
    return lo + (hi - lo) * wy


@numba.njit(cache=True, inline="always")
def _tri(x):
    """Triangle wave in [-1, 1] with period 1, the GLSL ``tri``."""
    return 1.0 - 4.0 * abs(x - math.floor(x) - 0.5)


@numba.njit(cache=True)
def _make_rays(xc, yc, eye, right, up, forward, near, origins, dirs):
    """World rays through pixel centres; direction = right*xc + up*yc + forward (unit z)."""
    for i in range(xc.shape[0]):
        dx = xc[i] * right[0] + yc[i] * up[0] + forward[0]
        dy = xc[i] * right[1] + yc[i] * up[1] + forward[1]
        dz = xc[i] * right[2] + yc[i] * up[2] + forward[2]
        dirs[i, 0], dirs[i, 1], dirs[i, 2] = dx, dy, dz
        origins[i, 0] = eye[0] + near * dx
        origins[i, 1] = eye[1] + near * dy
        origins[i, 2] = eye[2] + near * dz


@numba.njit(cache=True, inline="always")
def _bilinear(pyr, layer, off, size, u, v, ch):
    """One channel of mip level (``off``, ``size``) of ``layer`` at uv, repeating (GL_REPEAT,
    GL_LINEAR: texel centres at (i + 0.5) / size)."""
    x = (u - math.floor(u)) * size - 0.5
    y = (v - math.floor(v)) * size - 0.5
    x0, y0 = math.floor(x), math.floor(y)
    fx, fy = x - x0, y - y0
    c0, r0 = np.int64(x0) % size, np.int64(y0) % size
    c1, r1 = (c0 + 1) % size, (r0 + 1) % size
    a = pyr[layer, off + r0 * size + c0, ch] * (1.0 - fx) + pyr[layer, off + r0 * size + c1, ch] * fx
    b = pyr[layer, off + r1 * size + c0, ch] * (1.0 - fx) + pyr[layer, off + r1 * size + c1, ch] * fx
    return a * (1.0 - fy) + b * fy


@numba.njit(cache=True, parallel=True)
def _sample_textures(prim, tfar, bu, bv, dirs, near, far, faces, uv, layer_v, face_normals, density,
                     pyr, offs, sizes, focal, out_rgb, out_mask):  # fmt: skip
    """Texture colours (0-255) of the pixels that hit a textured face, trilinear between the
    two mip levels around GL's level of detail, estimated from the face's texel density
    (texels per metre), the hit distance and the view angle."""
    n_levels = offs.shape[0]
    for i in numba.prange(prim.shape[0]):
        p = prim[i]
        out_mask[i] = False
        if p < 0 or near + tfar[i] > far:
            continue
        f0, f1, f2 = faces[p, 0], faces[p, 1], faces[p, 2]
        layer = layer_v[f0]
        if layer < 0:
            continue
        u, v = bu[i], bv[i]
        w = 1.0 - u - v
        tu = w * uv[f0, 0] + u * uv[f1, 0] + v * uv[f2, 0]
        tv = w * uv[f0, 1] + u * uv[f1, 1] + v * uv[f2, 1]
        dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        dn = math.sqrt(dx * dx + dy * dy + dz * dz)
        cos = abs(dx * face_normals[p, 0] + dy * face_normals[p, 1] + dz * face_normals[p, 2]) / dn
        z = near + tfar[i]
        rho = density[p] * z * dn / (focal * max(cos, 0.05))  # texels per pixel (level 0)
        lod = min(max(math.log2(max(rho, 1e-12)), 0.0), n_levels - 1.0)
        k0 = np.int64(math.floor(lod))
        k1 = min(k0 + 1, n_levels - 1)
        t = lod - k0
        for ch in range(3):
            a = _bilinear(pyr, layer, offs[k0], sizes[k0], tu, tv, ch)
            b = _bilinear(pyr, layer, offs[k1], sizes[k1], tu, tv, ch)
            out_rgb[i, ch] = a * (1.0 - t) + b * t
        out_mask[i] = True


def mip_pyramid(layers: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L, T, 3) float32 texels of every mip level of square power-of-two ``layers``
    ((L, S, S, 3), row 0 = v 0) by 2x2 box averaging, as glGenerateMipmap, with each
    level's offset and side."""
    levels, side = [layers.astype(np.float32)], layers.shape[1]
    while side > 1:
        a = levels[-1]
        side //= 2
        levels.append(0.25 * (a[:, 0::2, 0::2] + a[:, 1::2, 0::2] + a[:, 0::2, 1::2] + a[:, 1::2, 1::2]))
    sizes = np.array([lv.shape[1] for lv in levels], np.int64)
    offs = np.concatenate([[0], np.cumsum(sizes[:-1] ** 2)]).astype(np.int64)
    pyr = np.concatenate([lv.reshape(len(layers), -1, 3) for lv in levels], axis=1)
    return np.ascontiguousarray(pyr), offs, sizes


def texel_density(positions: np.ndarray, uv: np.ndarray, faces: np.ndarray, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Per face: unit geometric normal, and texels of a ``side``-texel layer per metre
    (sqrt of uv area over world area), from which the level of detail follows."""
    p0, p1, p2 = (positions[faces[:, k]].astype(np.float64) for k in range(3))
    cross = np.cross(p1 - p0, p2 - p0)
    area = np.linalg.norm(cross, axis=1)
    normals = cross / np.maximum(area, 1e-30)[:, None]
    t0, t1, t2 = (uv[faces[:, k]].astype(np.float64) for k in range(3))
    e1, e2 = t1 - t0, t2 - t0
    uv_area = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    density = side * np.sqrt(uv_area / np.maximum(area, 1e-30))
    return np.ascontiguousarray(normals), np.ascontiguousarray(density)


@numba.njit(cache=True, parallel=True)
def _shade(prim, tfar, bu, bv, dirs, eye, near, far, positions, normals, colors, inst_v, mat_v, faces,
           table, light, seam_rgb, background, tex_rgb, tex_mask, rgb, depth, instance):  # fmt: skip
    """Per-pixel port of shading.FRAGMENT_SHADER; writes the three output images (flat).
    A pixel with ``tex_mask`` takes its albedo from ``tex_rgb`` (0-255), as the gl
    textured shader takes it from the texture, instead of the vertex colours."""
    n_mat = table.shape[0]
    for i in numba.prange(prim.shape[0]):
        p = prim[i]
        z = near + tfar[i]
        if p < 0 or z > far:
            rgb[i, 0], rgb[i, 1], rgb[i, 2] = background[0], background[1], background[2]
            depth[i] = 0.0
            instance[i] = 0
            continue
        f0, f1, f2 = faces[p, 0], faces[p, 1], faces[p, 2]
        u, v = bu[i], bv[i]
        w = 1.0 - u - v
        wx = eye[0] + z * dirs[i, 0]
        wy = eye[1] + z * dirs[i, 1]
        wz = eye[2] + z * dirs[i, 2]
        nx = w * normals[f0, 0] + u * normals[f1, 0] + v * normals[f2, 0]
        ny = w * normals[f0, 1] + u * normals[f1, 1] + v * normals[f2, 1]
        nz = w * normals[f0, 2] + u * normals[f1, 2] + v * normals[f2, 2]
        nn = math.sqrt(nx * nx + ny * ny + nz * nz) + 1e-30
        nx, ny, nz = nx / nn, ny / nn, nz / nn
        ex, ey, ez = eye[0] - wx, eye[1] - wy, eye[2] - wz
        en = math.sqrt(ex * ex + ey * ey + ez * ez) + 1e-30
        ex, ey, ez = ex / en, ey / en, ez / en
        if nx * ex + ny * ey + nz * ez < 0.0:  # two-sided
            nx, ny, nz = -nx, -ny, -nz
        ax, ay, az = abs(nx), abs(ny), abs(nz)
        if az >= max(ax, ay):
            s, t = wx, wy
        elif ax >= ay:
            s, t = wy, wz
        else:
            s, t = wx, wz
        m = mat_v[f0]
        if m >= n_mat:
            m = _PLAIN
        pr = table[m]
        sx, sy = pr[_CELL_X], pr[_CELL_Y]
        row = math.floor(t / sy)
        rf = row * sh.GOLDEN
        along = s + pr[_STAGGER] * (rf - math.floor(rf)) * sx
        col = math.floor(along / sx)
        lx, ly = along - col * sx, t - row * sy
        edge = min(min(lx, sx - lx), min(ly, sy - ly))
        tint = 1.0 + pr[_TINT] * (_hash2(np.int64(col), np.int64(row)) - 0.5)
        n01 = _vnoise(s * pr[_NOISE_FREQ], t * pr[_NOISE_FREQ])
        noise = pr[_NOISE_AMPL] * (n01 - 0.5)
        sf = pr[_STRIPE_FREQ]
        stripe = _tri((t + pr[_WOBBLE] * n01) * sf) * (1.0 + (_tri(s * sf) - 1.0) * pr[_WEAVE])
        k = pr[_ALBEDO] * (tint + noise + pr[_STRIPE_AMPL] * stripe)
        seam = edge < 0.5 * pr[_SEAM]
        lam = sh.AMBIENT + sh.DIFFUSE * max(nx * light[0] + ny * light[1] + nz * light[2], 0.0)
        hx, hy, hz = light[0] + ex, light[1] + ey, light[2] + ez
        hn = math.sqrt(hx * hx + hy * hy + hz * hz) + 1e-30
        spec = max((nx * hx + ny * hy + nz * hz) / hn, 0.0)
        for _ in range(sh.SPECULAR_SQUARINGS):
            spec *= spec
        gloss = pr[_SPECULAR] * spec + pr[_SHEEN] * (1.0 - (nx * ex + ny * ey + nz * ez))
        for ch in range(3):
            if tex_mask[i]:
                a = tex_rgb[i, ch] / 255.0 * k
            else:
                a = (w * colors[f0, ch] + u * colors[f1, ch] + v * colors[f2, ch]) / 255.0 * k
            if seam:
                a = a * pr[_SEAM_FACTOR] + (seam_rgb[ch] - a * pr[_SEAM_FACTOR]) * pr[_SEAM_ABS]
            c = min(max(a * lam + gloss, 0.0), 1.0)
            rgb[i, ch] = np.uint8(c * 255.0 + 0.5)
        depth[i] = z
        instance[i] = inst_v[f0]


def ray_driver() -> str:
    """The ray tracer's implementation: embree (through the embreex wheel) traces and
    numba-compiled code shades, so both versions decide the exact pixels."""
    from importlib.metadata import version  # noqa: PLC0415

    return f"embree via embreex {version('embreex')}; numba {numba.__version__}"


class RayRenderer:
    """Ray-casts a :class:`SceneMesh` from agent poses: ``render(pose) -> (rgb, depth, instance)``,
    the same contract and picture as :class:`GLRenderer`."""

    name = "ray"
    backend = name  # the earlier spelling of ``name``

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.camera.intrinsics

    def __init__(self, mesh: SceneMesh, camera: Camera):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.driver = ray_driver()
        self.camera = camera
        intrinsics = camera.intrinsics
        self._closed = False
        self._positions = np.ascontiguousarray(mesh.positions, np.float32)
        self._normals = np.ascontiguousarray(mesh.normals, np.float32)
        self._colors = np.ascontiguousarray(mesh.colors, np.float32)
        self._instance = np.ascontiguousarray(mesh.instance, np.int32)
        self._material = np.ascontiguousarray(mesh.material, np.int64)
        self._faces = np.ascontiguousarray(mesh.faces, np.int64)
        self._scene = None
        if mesh.num_triangles:
            self._scene = rtcore_scene.EmbreeScene()
            TriangleMesh(self._scene, self._positions, self._faces.astype(np.int32))
        self._table = sh.pattern_table()
        w, h = intrinsics.width, intrinsics.height
        self._xc, self._yc = camera.pixel_rays()  # (right, up) offsets; row 0 is the top
        self._origins = np.empty((w * h, 3), np.float32)
        self._dirs = np.empty((w * h, 3), np.float32)
        self._tex_rgb = np.zeros((w * h, 3), np.float32)
        self._tex_mask = np.zeros(w * h, np.bool_)
        self._texturing = None
        if mesh.textured and mesh.uv is not None and mesh.num_triangles:
            pyr, offs, sizes = mip_pyramid(sh.texture_layers(mesh.textures))
            face_normals, density = texel_density(mesh.positions, mesh.uv, self._faces, sh.TEXTURE_LAYER_PX)
            self._texturing = (np.ascontiguousarray(mesh.uv, np.float32), np.ascontiguousarray(mesh.layer, np.int64),
                               face_normals, density, pyr, offs, sizes)  # fmt: skip

    def render(self, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._closed:
            raise RuntimeError("RayRenderer.render called after close()")
        h, w = self.intrinsics.height, self.intrinsics.width
        eye, right, up, forward = self.camera.world_axes(pose)
        _make_rays(self._xc, self._yc, eye, right, up, forward, sh.NEAR_M, self._origins, self._dirs)
        n = w * h
        if self._scene is None:
            hit = {"primID": np.full(n, -1, np.int32), "tfar": np.zeros(n, np.float32)}
            hit["u"] = hit["v"] = hit["tfar"]
        else:
            hit = self._scene.run(self._origins, self._dirs, output=1)
        rgb = np.empty((n, 3), np.uint8)
        depth = np.empty(n, np.float32)
        instance = np.empty(n, np.int32)
        if self._texturing is not None:
            uv, layer, face_normals, density, pyr, offs, sizes = self._texturing
            _sample_textures(hit["primID"], hit["tfar"], hit["u"], hit["v"], self._dirs, sh.NEAR_M, sh.FAR_M,
                             self._faces, uv, layer, face_normals, density, pyr, offs, sizes,
                             self.intrinsics.fx, self._tex_rgb, self._tex_mask)  # fmt: skip
        _shade(hit["primID"], hit["tfar"], hit["u"], hit["v"], self._dirs, eye, sh.NEAR_M, sh.FAR_M,
               self._positions, self._normals, self._colors, self._instance, self._material, self._faces,
               self._table, _LIGHT, _SEAM_RGB, _BACKGROUND, self._tex_rgb, self._tex_mask,
               rgb, depth, instance)  # fmt: skip
        return rgb.reshape(h, w, 3), depth.reshape(h, w), instance.reshape(h, w)

    def close(self) -> None:
        """Drop the embree scene; safe to call twice."""
        self._closed = True
        self._scene = None

    def __enter__(self) -> RayRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
