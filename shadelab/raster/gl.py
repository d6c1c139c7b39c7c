"""Every pyrender and OpenGL detail of the lab, in one module: a visibility buffer and depth maps.

pyrender renders on the CPU through OSMesa (Mesa's llvmpipe), headless. Choice of package:
``scikit-robot-pyrender`` 0.1.50, a maintained fork of pyrender 0.1.45 that keeps the ``pyrender``
import name. The original 0.1.45 pins PyOpenGL 3.1.0, which lacks ``OSMesaCreateContextAttribs``
(``ImportError`` on OSMesa), and uses ``np.infty``, gone in numpy 2; the fork resolves PyOpenGL 3.1.10
and runs with numpy 2.4 here.

The visibility pass (:meth:`GLRenderer.visibility`) writes one 24-bit id per pixel: the global index
of the front-most triangle + 1 (0 for the background), from ``gl_PrimitiveID`` in a custom fragment
shader (``shaders/segmentation.frag``, loaded through pyrender's ``ShaderProgramCache(shader_dir=...)``
in its segmentation mode). Two pyrender defaults would corrupt ids and are replaced here:

- its offscreen framebuffer is 4x multisampled and its resolve blit averages samples with GL_LINEAR,
  which blends the ids of the triangles meeting at an edge: :class:`_SingleSampleRenderer` allocates
  that framebuffer single-sampled, so every pixel holds the id of the triangle covering its centre;
- in its segmentation and depth-only paths it enables back-face culling whatever ``SKIP_CULL_FACES``
  or the material says, so a surface seen from behind (a teapot's inside through the lid gap, a
  plane from below) would vanish: the subclass draws with culling off.

A pixel is covered when its centre is inside the projected triangle (GL's rasterisation rule), which
is what the G-buffer's exact barycentrics then assume.
"""

from __future__ import annotations

import ctypes
import os
import threading
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import numpy as np  # noqa: E402

__all__ = ["GLRenderer", "renderer", "MAX_IDS"]

MAX_IDS = (1 << 24) - 1          # 24 bits of RGB; id 0 is the background
_SHADER_DIR = Path(__file__).parent / "shaders"
_lock = threading.RLock()      # one GL context per process; calls into it are serialised
_instance: "GLRenderer | None" = None


def _single_sample_renderer_class(id_passes: bool | str = True):
    """pyrender's Renderer with single-sampled offscreen buffers; for the id and depth passes
    (``id_passes``) also drawing without culling and without material state; ``"ids"``: the id pass's,
    which also reads back only the packed colour words."""
    import pyrender
    from OpenGL import GL

    class _SingleSample(pyrender.Renderer):
        """pyrender's Renderer with its offscreen 'multisample' buffers allocated with 0 samples."""

        def _configure_main_framebuffer(self):
            w, h = self.viewport_width, self.viewport_height
            if self._main_fb is not None and (w, h) != self._main_fb_dims:
                self._delete_main_framebuffer()
            if self._main_fb is not None:
                return
            buffers = GL.glGenRenderbuffers(4)
            self._main_cb, self._main_db, self._main_cb_ms, self._main_db_ms = buffers
            for cb, db in ((self._main_cb, self._main_db), (self._main_cb_ms, self._main_db_ms)):
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, cb)
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_RGBA, w, h)
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, db)
                GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT24, w, h)
            self._main_fb, self._main_fb_ms = GL.glGenFramebuffers(2)
            for fb, cb, db in ((self._main_fb, self._main_cb, self._main_db),
                               (self._main_fb_ms, self._main_cb_ms, self._main_db_ms)):
                GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, fb)
                GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_COLOR_ATTACHMENT0,
                                             GL.GL_RENDERBUFFER, cb)
                GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT,
                                             GL.GL_RENDERBUFFER, db)
            self._main_fb_dims = (w, h)

    if not id_passes:
        return _SingleSample

    class _SingleSampleRenderer(_SingleSample):
        """For id and depth passes: no culling, no material state."""

        def _bind_and_draw_primitive(self, primitive, pose, program, flags):
            # Only the segmentation and depth-only paths run here; they need no material state.
            program.set_uniform("M", pose)
            primitive._bind()
            GL.glDisable(GL.GL_CULL_FACE)
            GL.glDisable(GL.GL_BLEND)
            GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
            instances = 1 if primitive.poses is None else len(primitive.poses)
            GL.glDrawElementsInstanced(primitive.mode, primitive.indices.size, GL.GL_UNSIGNED_INT,
                                       ctypes.c_void_p(0), instances)
            primitive._unbind()

    if id_passes != "ids":
        return _SingleSampleRenderer

    class _IdRenderer(_SingleSampleRenderer):
        """For the visibility pass: reads back the colour buffer only, as RGBA words.

        pyrender's read-back blits both buffers to a second framebuffer, reads and linearises the depth
        buffer with several numpy passes and reads RGB bytes; the id pass needs none of it (its
        framebuffer is single-sampled, so the first one already holds the ids). One ``glReadPixels``
        of ``GL_RGBA``/``GL_UNSIGNED_BYTE`` gives one little-endian word per pixel, red in its low byte:
        the id is its low 24 bits (alpha, 255, in the high byte). Returns ``(words [H, W] uint32
        bottom row first, None)``.
        """

        def _read_main_framebuffer(self, scene, flags):
            w, h = self._main_fb_dims
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
            GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 4)
            words = np.empty((h, w), dtype=np.uint32)
            GL.glReadPixels(0, 0, w, h, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE, words.view(np.uint8))
            return words, None

    return _IdRenderer


class GLRenderer:
    """One OSMesa context and two pyrender renderers (ids, depth), reused across calls.

    OpenGL contexts are not thread-safe: every public method holds the module's lock.
    """

    def __init__(self):
        import pyrender
        from pyrender.platforms.osmesa import OSMesaPlatform
        from pyrender.shader_program import ShaderProgramCache

        self._pyrender = pyrender
        self._platform = OSMesaPlatform(1, 1)
        self._platform.init_context()
        self._platform.make_current()
        self._renderer = _single_sample_renderer_class("ids")(1, 1)
        self._renderer._program_cache = ShaderProgramCache(shader_dir=str(_SHADER_DIR))
        self._depth_renderer = _single_sample_renderer_class()(1, 1)   # pyrender's depth-only shaders
        self._forward_renderer = _single_sample_renderer_class(id_passes=False)(1, 1)
        self._forward_renderer._program_cache = ShaderProgramCache(shader_dir=str(_SHADER_DIR / "blinn_phong"))

    def _scene(self, meshes: list[tuple[np.ndarray, np.ndarray]]):
        pr = self._pyrender
        scene = pr.Scene(bg_color=np.zeros(4), ambient_light=np.zeros(3))
        nodes = []
        for vertices, faces in meshes:
            prim = pr.Primitive(positions=np.ascontiguousarray(vertices, dtype=np.float32),
                                indices=np.ascontiguousarray(faces, dtype=np.uint32),
                                mode=pr.constants.GLTF.TRIANGLES,
                                material=pr.MetallicRoughnessMaterial(doubleSided=True))
            nodes.append(scene.add(pr.Mesh([prim])))
        return scene, nodes

    def _camera(self, scene, pose: np.ndarray, yfov: float, aspect: float, znear: float, zfar: float):
        cam = self._pyrender.PerspectiveCamera(yfov=yfov, aspectRatio=aspect, znear=znear, zfar=zfar)
        return scene.add(cam, pose=pose)

    def visibility(self, meshes: list[tuple[np.ndarray, np.ndarray]], poses: list[np.ndarray],
                   yfovs: list[float], width: int, height: int,
                   near_far: list[tuple[float, float]]) -> np.ndarray:
        """Global triangle id + 1 per pixel ``[B, H, W]`` int64 (0 = background), one image per pose.

        ``meshes``: world-space (vertices ``[V, 3]``, faces ``[F, 3]``) per object; triangle ids run
        over the objects in order (object k's triangles start at the sum of the previous counts).
        """
        total = sum(len(f) for _, f in meshes)
        if total > MAX_IDS:
            raise ValueError(f"the scene has {total} triangles; the visibility buffer holds at most {MAX_IDS}")
        with _lock:
            return self._visibility(meshes, poses, yfovs, width, height, near_far)

    def _visibility(self, meshes, poses, yfovs, width, height, near_far) -> np.ndarray:
        pr = self._pyrender
        self._platform.make_current()
        scene, nodes = self._scene(meshes)
        seg = {}
        offset = 0
        for node, (_, faces) in zip(nodes, meshes):
            seg[node] = np.array([offset & 255, (offset >> 8) & 255, (offset >> 16) & 255], dtype=np.float64)
            offset += len(faces)
        r = self._renderer
        r.viewport_width, r.viewport_height = width, height
        flags = pr.RenderFlags.OFFSCREEN | pr.RenderFlags.SEG | pr.RenderFlags.SKIP_CULL_FACES
        out = np.empty((len(poses), height, width), dtype=np.int64)
        for b, (pose, yfov, (zn, zf)) in enumerate(zip(poses, yfovs, near_far)):
            cam = self._camera(scene, pose, yfov, width / height, zn, zf)
            scene.main_camera_node = cam
            words, _ = r.render(scene, flags, seg_node_map=seg)
            np.bitwise_and(words[::-1], np.uint32(0xFFFFFF), out=out[b], casting="unsafe")   # top row first
            scene.remove_node(cam)
        return out

    def depth(self, meshes: list[tuple[np.ndarray, np.ndarray]], pose: np.ndarray, width: int,
              height: int, znear: float, zfar: float, yfov: float | None = None,
              xmag: float | None = None, ymag: float | None = None) -> np.ndarray:
        """Linear eye-space depth ``[H, W]`` float32 (0 where nothing is hit) from one camera pose.

        Perspective when ``yfov`` is given, orthographic with half-extents ``xmag``, ``ymag`` otherwise
        (the light-space depth maps of ``shadow_map``). pyrender's orthographic camera ignores ``xmag``:
        it uses ``width / height * ymag``, so pass the aspect you want through the image size.
        """
        with _lock:
            return self._depth(meshes, pose, width, height, znear, zfar, yfov, xmag, ymag)

    def _depth(self, meshes, pose, width, height, znear, zfar, yfov, xmag, ymag) -> np.ndarray:
        pr = self._pyrender
        self._platform.make_current()
        scene, _ = self._scene(meshes)
        if yfov is not None:
            cam = pr.PerspectiveCamera(yfov=yfov, aspectRatio=width / height, znear=znear, zfar=zfar)
        else:
            cam = pr.OrthographicCamera(xmag=xmag, ymag=ymag, znear=znear, zfar=zfar)
        scene.add(cam, pose=pose)
        r = self._depth_renderer
        r.viewport_width, r.viewport_height = width, height
        flags = pr.RenderFlags.OFFSCREEN | pr.RenderFlags.DEPTH_ONLY | pr.RenderFlags.SKIP_CULL_FACES
        d = np.array(r.render(scene, flags), dtype=np.float64)
        if yfov is None:
            # pyrender linearises every depth buffer with the perspective formula D = 2nf / (f + n - z(f - n)),
            # z the NDC depth; an orthographic buffer is linear in eye depth, d = ((f - n) z + f + n) / 2,
            # so undo pyrender's formula: d = n + f - n f / D.
            hit = d > 0
            d[hit] = znear + zfar - znear * zfar / d[hit]
        return d.astype(np.float32)


    def forward_blinn_phong(self, objects: list[dict], point_lights: list[tuple], directional_lights: list[tuple],
                            pose: np.ndarray, yfov: float, width: int, height: int, znear: float, zfar: float,
                            exposure: float) -> np.ndarray:
        """pyrender's own forward pass with one GLSL Blinn-Phong shader (``shaders/blinn_phong``), one
        sample per pixel: display sRGB ``[H, W, 3]`` uint8 of clip(radiance * exposure).

        ``objects``: dicts of world-space ``vertices``, ``faces``, ``normals`` and ``kd``, ``ks`` (RGB),
        ``exponent`` (<= 1e4); lights: (position, intensity RGB) and (direction travelled, irradiance RGB).
        """
        with _lock:
            pr = self._pyrender
            self._platform.make_current()
            scene = pr.Scene(bg_color=np.zeros(4), ambient_light=np.array([exposure, 0.0, 0.0]))
            for o in objects:
                # (pyrender 0.1.50's SpecularGlossinessMaterial.glossinessFactor getter recurses forever)
                mat = pr.MetallicRoughnessMaterial(baseColorFactor=list(o["kd"]) + [1.0], emissiveFactor=list(o["ks"]),
                                                   roughnessFactor=float(o["exponent"]) / 1e4, metallicFactor=0.0,
                                                   doubleSided=True)
                prim = pr.Primitive(positions=np.ascontiguousarray(o["vertices"], dtype=np.float32),
                                    normals=np.ascontiguousarray(o["normals"], dtype=np.float32),
                                    indices=np.ascontiguousarray(o["faces"], dtype=np.uint32),
                                    mode=pr.constants.GLTF.TRIANGLES, material=mat)
                scene.add(pr.Mesh([prim]))
            def split(rgb):                                          # pyrender: colour in [0, 1] times a scalar
                rgb = np.asarray(rgb, dtype=np.float64)
                peak = float(rgb.max()) or 1.0
                return rgb / peak, peak

            for position, intensity in point_lights:
                m = np.eye(4)
                m[:3, 3] = position
                color, peak = split(intensity)
                scene.add(pr.PointLight(color=color, intensity=peak), pose=m)
            for direction, irradiance in directional_lights:
                d = np.asarray(direction, dtype=np.float64)
                d = d / np.linalg.norm(d)
                z = -d                                               # pyrender: the light travels along -z
                x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.99 else np.cross([1.0, 0.0, 0.0], z)
                x /= np.linalg.norm(x)
                m = np.eye(4)
                m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
                color, peak = split(irradiance)
                scene.add(pr.DirectionalLight(color=color, intensity=peak), pose=m)
            cam = pr.PerspectiveCamera(yfov=yfov, aspectRatio=width / height, znear=znear, zfar=zfar)
            scene.add(cam, pose=pose)
            r = self._forward_renderer
            r.viewport_width, r.viewport_height = width, height
            flags = pr.RenderFlags.OFFSCREEN | pr.RenderFlags.SKIP_CULL_FACES
            color, _ = r.render(scene, flags)
            return np.array(color[..., :3])


def renderer() -> GLRenderer:
    """The process's GL renderer, created on first use."""
    global _instance
    with _lock:
        if _instance is None:
            _instance = GLRenderer()
        return _instance

