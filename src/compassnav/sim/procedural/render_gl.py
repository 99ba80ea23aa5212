"""``gl`` renderer: moderngl on a headless EGL context (Mesa llvmpipe on CPU machines).

Why this design (benchmarks/README.md, "Rendering": bench_render.py on 2 CPU cores): one
rasterisation pass into a framebuffer with three colour attachments (RGBA8 colour, R32F z-depth, R32I instance id)
gives RGB + depth + segmentation at once, ~3x faster than the ray-casting fallback. The
faces are drawn in their occluders-first order (:mod:`draw_order`) as runs of one material, each run with a
program whose pattern is folded in at compile time (:func:`shading.material_fragment_shader`):
the same pixels as one draw call of the generic shader, ~20% less shading work on llvmpipe. The mesh is uploaded once; the framebuffer is allocated once and
reused; each frame is read back straight into fresh numpy arrays (``read_into``), so
memory stays flat over thousands of frames and callers may keep the arrays.

The projection matrix flips the image's y axis, so the framebuffer's first row in
memory is the top image row: no flip copy after readback. Depth is written by the
fragment shader as the exact distance along the optical axis (habitat's z-depth),
not recovered from the non-linear depth buffer.
"""

from __future__ import annotations

import threading

import cv2
import numpy as np

from compassnav.sim.mesh import Material, SceneMesh
from compassnav.sim.procedural.draw_order import (  # noqa: F401 - re-exported, the renderer's API
    cull_groups,
    draw_codes,
    material_runs,
    occluders_first,
    occluders_order,
    sampled_faces,
    unculled_faces,
)
from compassnav.sim.procedural.frustum import FaceChunks
from compassnav.sim.procedural.occlusion import WallOcclusion
from compassnav.sim.procedural.shading import (
    BACKGROUND_RGB,
    FAR_M,
    FRAGMENT_SHADER,
    INSTANCE_FRAGMENT_SHADER,
    MATERIAL_VERTEX_SHADER,
    NEAR_M,
    TEXTURED_VERTEX_SHADER,
    VERTEX_SHADER,
    material_fragment_shader,
    texture_layers,
    textured_fragment_shader,
)
from compassnav.sim.types import Camera, CameraIntrinsics, Pose

EGL_BACKEND = "egl"  # moderngl otherwise tries X11 first and fails headless
_RGB_CHANNELS = 3
_RGBA_CHANNELS = 4  # the colour target's channels
_GENERIC = -1  # program key of the generic shader (``per_material=False``)
_IDS = -2  # program key of the instance-only shader
_CORNERS = 3  # indices a face


def gl_driver(info: dict[str, object]) -> str:
    """One line naming the OpenGL implementation behind a context (moderngl's ``ctx.info``):
    the rasteriser (e.g. Mesa llvmpipe with its LLVM version) decides the exact pixels,
    so a dataset records it next to the renderer's name."""
    return f"{info.get('GL_RENDERER')}; OpenGL {info.get('GL_VERSION')}; {info.get('GL_VENDOR')}"


class GLUnavailableError(RuntimeError):
    """No EGL/OpenGL 3.3 context could be created (missing Mesa EGL libraries)."""


def view_projection(pose: Pose, camera: Camera) -> np.ndarray:
    """4x4 world -> clip matrix (row-major) of ``camera`` at ``pose``, clip y pointing
    down the image (the camera's pitch is in its axes, :meth:`Camera.world_axes`)."""
    eye, right, up, forward = camera.world_axes(pose)
    intrinsics = camera.intrinsics
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -forward  # OpenGL camera looks down -z
    view[:3, 3] = -view[:3, :3] @ eye
    n, f = NEAR_M, FAR_M
    w, h = intrinsics.width, intrinsics.height
    proj = np.zeros((4, 4))
    proj[0, 0] = 2.0 * intrinsics.fx / w
    proj[0, 2] = 1.0 - 2.0 * intrinsics.cx / w  # 0 for a centred principal point
    proj[1, 1] = -2.0 * intrinsics.fy / h  # negative: row 0 of the framebuffer = image top
    proj[1, 2] = -(1.0 - 2.0 * intrinsics.cy / h)
    proj[2, 2] = -(f + n) / (f - n)
    proj[2, 3] = -2.0 * f * n / (f - n)
    proj[3, 2] = -1.0
    return proj @ view


class GLRenderer:
    """Rasterises a :class:`SceneMesh` from agent poses: ``render(pose) -> (rgb, depth, instance)``.

    ``rgb`` is (H, W, 3) uint8, ``depth`` (H, W) float32 metres along the optical axis
    (0 = no surface), ``instance`` (H, W) int32 object ids (0 = structure or nothing).
    ``per_material=False`` draws with the one generic shader (the reference the
    specialised programs are tested against: same pixels, slower).

    ``render_color_depth`` and ``render_instance`` split the frame in two passes over the
    same faces in the same order: a consumer that never reads the ids (GenData's ObjectNav
    decisions) skips the third render target, ~15% of a frame on llvmpipe; the ids pass
    alone costs a third of a frame. The arrays equal those of ``render``.
    """

    name = "gl"
    backend = name  # the earlier spelling of ``name``

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return self.camera.intrinsics

    def __init__(self, mesh: SceneMesh, camera: Camera, *, per_material: bool = True, cull_back_faces: bool = False,
                 occlusion_culling: bool = True):
        """``cull_back_faces``: skip the faces seen from behind before they are rasterised
        (~20% of a llvmpipe frame at the authors' view). Only for meshes of closed primitives
        wound counter-clockwise seen from outside, as the procedural houses (a surface meant
        to be seen from its back, such as the inside of one box room, would vanish); faces
        of ``Material.TEXTURED`` (catalog models, not closed) are culled only where the
        mesh puts them on a closed piece (``SceneMesh.closed``, :func:`unculled_faces`).

        Textures: faces of ``Material.TEXTURED`` with a ``layer`` sample the mesh's textures
        (resampled to :data:`TEXTURE_LAYER_PX`, mipmapped, trilinear, repeating) in the
        per-material programs; the generic reference shader draws their vertex colour.

        ``occlusion_culling``: skip the pieces the mesh's ``occluders`` (a house's walls) hide
        from the camera (:mod:`.occlusion`; the same pixels). A mesh without occluders draws
        everything in the frustum either way."""
        try:
            import moderngl
        except ImportError as exc:  # pragma: no cover - moderngl is a core dependency
            raise GLUnavailableError(f"moderngl is not installed: {exc}") from exc
        try:
            self._ctx = moderngl.create_standalone_context(backend=EGL_BACKEND, require=330)
        except Exception as exc:  # moderngl raises plain Exception for missing EGL
            raise GLUnavailableError(
                f"cannot create a headless EGL OpenGL 3.3 context: {exc}"
            ) from exc
        self.camera = camera
        self._closed = True  # until every GL object exists: __del__ must not close half an object
        try:
            self._setup(mesh, camera.intrinsics, per_material, cull_back_faces, occlusion_culling)
        except Exception:
            self._ctx.release()
            raise
        self._closed = False

    def _setup(self, mesh: SceneMesh, intrinsics: CameraIntrinsics, per_material: bool, cull_back_faces: bool,
               occlusion_culling: bool) -> None:
        """Allocate the framebuffers, then upload the mesh (:meth:`set_mesh`)."""
        import moderngl

        ctx = self._ctx
        self._lock = threading.Lock()
        self._per_material = per_material
        self._programs: dict[tuple[str, int], object] = {}  # compiled once per context, kept across meshes
        self._progs: dict[int, object] = {}  # material -> its specialised program (this mesh's)
        self._vaos: dict[int, object] = {}
        self._progs_cd: dict[int, object] = {}  # the same without the ids output
        self._vaos_cd: dict[int, object] = {}
        self._progs_ids: dict[int, object] = {}  # the ids pass (one program)
        self._vaos_ids: dict[int, object] = {}
        self._buffers: list = []
        self._runs: list[tuple[int, int, int, bool]] = []  # (program key, first, count, uncull)
        self._ids_runs: list[tuple[int, int, int, bool]] = []
        self._chunks: FaceChunks | None = None  # frustum culling of this mesh's faces
        self._occlusion: WallOcclusion | None = None  # and its walls' occlusion culling
        self._textures = None  # this mesh's texture array, if it has textures
        self._cull = cull_back_faces
        self._occlusion_culling = occlusion_culling
        self.generation = 0  # bumped by set_mesh: what a deferred ids read checks it still draws
        with ctx:  # several renderers may live in one process: make ours current
            self.driver = gl_driver(ctx.info)
            ctx.enable(moderngl.DEPTH_TEST)
            if cull_back_faces:
                ctx.enable(moderngl.CULL_FACE)
                # the projection flips y (row 0 = image top), which mirrors the winding on
                # screen: faces wound counter-clockwise seen from outside arrive clockwise
                ctx.front_face, ctx.cull_face = "cw", "back"
            size = (intrinsics.width, intrinsics.height)
            self._color = ctx.texture(size, 4, dtype="f1")
            self._depth = ctx.texture(size, 1, dtype="f4")
            self._instance = ctx.texture(size, 1, dtype="i4")
            self._zbuffer = ctx.depth_renderbuffer(size)
            self._fbo = ctx.framebuffer([self._color, self._depth, self._instance], self._zbuffer)
            self._fbo_cd = ctx.framebuffer([self._color, self._depth], self._zbuffer)
            self._fbo_ids = ctx.framebuffer([self._instance], self._zbuffer)
            self._clear = tuple(c / 255.0 for c in BACKGROUND_RGB)
        # colour is read as RGBA (a plain copy for Mesa) and packed to RGB by OpenCV: 0.2 ms
        # a 960x540 frame against 0.9 ms for Mesa's per-pixel RGB conversion (a numpy slice
        # copy costs 5.8 ms); the scratch buffer is only touched under the pass's lock
        self._rgba = np.empty((intrinsics.height, intrinsics.width, _RGBA_CHANNELS), np.uint8)
        self._load_mesh(mesh)

    def set_mesh(self, mesh: SceneMesh) -> None:
        """Draw ``mesh`` from now on, in the same context: the programs compiled for earlier
        meshes are kept (a new scene costs an upload, not a context and its shaders)."""
        if self._closed:
            raise RuntimeError("GLRenderer.set_mesh called after close()")
        self._load_mesh(mesh)

    def _program(self, kind: str, material: int):
        key = (kind, material)
        prog = self._programs.get(key)
        if prog is None:
            if kind == "generic":
                vertex, fragment = VERTEX_SHADER, FRAGMENT_SHADER
            elif kind == "ids":
                vertex, fragment = MATERIAL_VERTEX_SHADER, INSTANCE_FRAGMENT_SHADER
            elif material == Material.TEXTURED:
                vertex, fragment = TEXTURED_VERTEX_SHADER, textured_fragment_shader(instance=kind == "full")
            else:
                vertex, fragment = MATERIAL_VERTEX_SHADER, material_fragment_shader(material, instance=kind == "full")
            prog = self._programs[key] = self._ctx.program(vertex_shader=vertex, fragment_shader=fragment)
        return prog

    def _load_mesh(self, mesh: SceneMesh) -> None:
        """Upload ``mesh`` (replacing the previous one) and bind the programs it needs."""
        ctx = self._ctx
        with self._lock, ctx:
            for obj in [*self._vaos.values(), *self._vaos_cd.values(), *self._vaos_ids.values(), *self._buffers]:
                obj.release()
            for table in (self._progs, self._vaos, self._progs_cd, self._vaos_cd, self._progs_ids, self._vaos_ids):
                table.clear()
            self._buffers, self._runs, self._ids_runs, self._textures = [], [], [], None
            self._chunks = self._occlusion = None
            self.generation += 1
            if not mesh.num_triangles:
                return
            ids = np.stack([mesh.instance.astype(np.int32), mesh.material.astype(np.int32)], axis=1)
            arrays = [
                (mesh.positions.astype(np.float32), "3f", "in_position"),
                (mesh.normals.astype(np.float32), "3f", "in_normal"),
                (mesh.colors.astype(np.uint8), "3f1", "in_color"),  # u8 normalised to [0, 1]
                (ids, "2i", "in_ids"),
            ]
            if mesh.uv is not None or (mesh.material == Material.TEXTURED).any():
                n = len(mesh.positions)
                uv = mesh.uv if mesh.uv is not None else np.zeros((n, 2), np.float32)
                layer = mesh.layer if mesh.layer is not None else np.full(n, -1, np.int32)
                arrays += [(uv.astype(np.float32), "2f", "in_uv"), (layer.astype(np.int32), "i", "in_layer")]
            if mesh.textures:
                import moderngl

                layers = texture_layers(mesh.textures)
                side = layers.shape[1]
                self._textures = ctx.texture_array((side, side, len(layers)), 3, layers.tobytes())
                self._textures.build_mipmaps()
                self._textures.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
                self._textures.repeat_x = self._textures.repeat_y = True
                self._buffers.append(self._textures)
            content = []
            for data, fmt, name in arrays:
                buf = ctx.buffer(np.ascontiguousarray(data).tobytes())
                self._buffers.append(buf)
                content.append((buf, fmt, name))
            order = occluders_order(mesh)
            faces = np.ascontiguousarray(mesh.faces[order], dtype=np.uint32)
            codes = draw_codes(mesh)[order]
            unculled = codes >= 2  # draw_codes: 2 x unculled + sampled
            index = ctx.buffer(faces.tobytes())
            self._buffers.append(index)

            def bind(key: int, prog, progs: dict[int, object], vaos: dict[int, object]) -> None:
                progs[key] = prog
                # skip_errors: a pass that reads fewer attributes (the ids pass) binds only its own
                vaos[key] = ctx.vertex_array(prog, content, index_buffer=index, index_element_size=4,
                                             skip_errors=True)

            # one program per material drawn (the pattern folded in at compile time), the
            # faces' order kept: a run of one material is one draw call
            runs = material_runs(mesh, faces, codes)
            self._chunks = FaceChunks(mesh, faces, split=codes)
            if self._occlusion_culling and mesh.occluders is not None and len(mesh.occluders):
                self._occlusion = WallOcclusion(mesh.occluders, mesh.instance[faces[self._chunks.starts, 0]],
                                                self._chunks.lo, self._chunks.hi)
            if not self._per_material:
                self._runs = cull_groups(_GENERIC, runs, unculled)
                bind(_GENERIC, self._program("generic", _GENERIC), self._progs, self._vaos)
                return
            self._runs = [(m, first, count, bool(unculled[first // _CORNERS])) for m, first, count in runs]
            self._ids_runs = cull_groups(_IDS, runs, unculled)
            for m in sorted({run[0] for run in self._runs}):
                bind(m, self._program("full", m), self._progs, self._vaos)
                bind(m, self._program("color_depth", m), self._progs_cd, self._vaos_cd)
            bind(_IDS, self._program("ids", _IDS), self._progs_ids, self._vaos_ids)

    def render(self, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """RGB, depth and instance ids in one pass."""
        h, w = self.camera.intrinsics.height, self.camera.intrinsics.width
        rgb = np.empty((h, w, _RGB_CHANNELS), np.uint8)
        depth = np.empty((h, w), np.float32)
        instance = np.empty((h, w), np.int32)
        self._pass(pose, self._fbo, self._progs, self._vaos, self._runs,
                   [(rgb, _RGB_CHANNELS, 0, "f1"), (depth, 1, 1, "f4"), (instance, 1, 2, "i4")])
        return rgb, depth, instance

    def render_color_depth(self, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """``render(pose)[:2]`` without drawing the instance ids."""
        if not self._progs_cd:  # the generic reference program, or an empty mesh
            rgb, depth, _ = self.render(pose)
            return rgb, depth
        h, w = self.camera.intrinsics.height, self.camera.intrinsics.width
        rgb = np.empty((h, w, _RGB_CHANNELS), np.uint8)
        depth = np.empty((h, w), np.float32)
        self._pass(pose, self._fbo_cd, self._progs_cd, self._vaos_cd, self._runs,
                   [(rgb, _RGB_CHANNELS, 0, "f1"), (depth, 1, 1, "f4")])
        return rgb, depth

    def render_instance(self, pose: Pose) -> np.ndarray:
        """``render(pose)[2]``: the same faces in the same order, ids only."""
        if not self._progs_ids:
            return self.render(pose)[2]
        h, w = self.camera.intrinsics.height, self.camera.intrinsics.width
        instance = np.empty((h, w), np.int32)
        self._pass(pose, self._fbo_ids, self._progs_ids, self._vaos_ids, self._ids_runs, [(instance, 1, 0, "i4")])
        return instance

    def _pass(self, pose: Pose, fbo, progs: dict, vaos: dict, runs: list[tuple[int, int, int, bool]],
              reads: list[tuple[np.ndarray, int, int, str]]) -> None:
        """Clear ``fbo``, draw ``runs`` with ``progs`` and read its attachments into ``reads``'
        arrays ((array, components, attachment, dtype))."""
        if self._closed:
            raise RuntimeError("GLRenderer.render called after close()")
        eye, _, _, forward = self.camera.world_axes(pose)
        # one pass at a time: a deferred ids read may come from another thread than the frame's
        with self._lock, self._ctx:  # make this renderer's context current (restored on exit)
            fbo.use()
            # one clear for all attachments: 0.0 is also integer 0 and "no hit" depth
            fbo.clear(*self._clear, 0.0, depth=1.0)
            if runs:
                vp = view_projection(pose, self.camera)
                mvp = vp.T.astype(np.float32).tobytes()  # GLSL is column-major
                visible = self._chunks.visible(vp) if self._chunks is not None else None
                if self._occlusion is not None and visible is not None:  # both judge the same chunks
                    visible &= self._occlusion.visible(eye)
                for prog in progs.values():
                    prog["u_mvp"].write(mvp)
                    if prog.get("u_eye", None) is not None:  # the ids pass has no shading uniforms
                        prog["u_eye"].value = tuple(eye)
                        prog["u_forward"].value = tuple(forward)
                if self._textures is not None:
                    self._textures.use(location=0)  # u_textures reads unit 0 (its default)
                for key, first, count, uncull in runs:
                    draws = [(first, count)] if visible is None else self._chunks.draws(first, count, visible)
                    if not draws:
                        continue
                    if uncull and self._cull:
                        self._ctx.disable(self._ctx.CULL_FACE)
                    for at, n in draws:
                        vaos[key].render(vertices=n, first=at)
                    if uncull and self._cull:
                        self._ctx.enable(self._ctx.CULL_FACE)
            for array, components, attachment, dtype in reads:
                if components == _RGB_CHANNELS and dtype == "f1":
                    fbo.read_into(self._rgba, components=_RGBA_CHANNELS, attachment=attachment, dtype=dtype)
                    if cv2.cvtColor(self._rgba, cv2.COLOR_RGBA2RGB, dst=array) is not array:  # OpenCV allocates
                        raise RuntimeError(f"colour array {array.shape} does not match the frame {self._rgba.shape}")
                else:
                    fbo.read_into(array, components=components, attachment=attachment, dtype=dtype)

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Free GPU objects and the context; safe to call twice."""
        if self._closed:
            return
        self._closed = True
        objs = [*self._vaos.values(), *self._vaos_cd.values(), *self._vaos_ids.values(), *self._buffers]
        objs += [self._fbo, self._fbo_cd, self._fbo_ids, self._zbuffer, self._color, self._depth, self._instance]
        objs += list(self._programs.values())
        with self._ctx:
            for obj in objs:
                obj.release()
        self._ctx.release()

    def __enter__(self) -> GLRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # contexts are process resources: free them with the object
        try:
            self.close()
        except Exception:
            pass
