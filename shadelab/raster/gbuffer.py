"""The G-buffer: a frozen, batched, channel-last record of what each pixel's centre ray hit.

PyTorch3D's ``Fragments`` is the model. Stored: the visibility (``mask``; the foreground's global
faces, whose ``instance_id`` and ``triangle_id`` images are built on first access) and the exact float64
barycentrics and ray distances of the foreground (the ``barycentric`` image likewise). Every other channel is a declared
attribute (:data:`CHANNEL_SPECS`: shape, frame, meaning), derived from the meshes on first access only
and cached, so a technique's ``needs`` decide which are ever computed.

Channels (all ``[B, H, W, C]``, channel-last, world frame, zero on the background; ``dtype`` float32
unless asked otherwise):

=================== == ====================================================================
position             3 the hit point on the pixel's ray
geometric_normal     3 the triangle's unit normal, on the side of its vertex normals
normal               3 the interpolated vertex normal, renormalised
shading_normal       3 ``normal`` perturbed by the material's height or normal map (= normal without)
tangent              3 the interpolated vertex tangent, orthonormalised against shading_normal
bitangent            3 shading_normal x tangent: (tangent, bitangent, shading_normal) is right-handed
uv                   2 interpolated texture coordinates (0 for meshes without them)
view                 3 unit vector from the surface to the eye
depth                1 distance from the eye along the ray
=================== == ====================================================================

``gb.material(name)`` samples a material parameter at every pixel; ``gb.interpolate(values)``
interpolates per-vertex values with the exact barycentrics (Gouraud); ``gb.pixels()`` compacts the
foreground to ``[N, C]`` with a ``scatter`` back, so kernels never shade the background.
``gb.restricted(needs)`` is the same G-buffer that refuses to derive a channel outside ``needs``
(:class:`UndeclaredChannelError`): the protocol tests shade through it, so a kernel that reads a channel
it did not declare fails.

>>> spec = CHANNEL_SPECS["normal"]
>>> (spec.components, spec.frame)
(3, 'world')
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import Iterator, Sequence

import torch

from shadelab.geometry.frames import F64, tangent_frame, unit
from shadelab.raster.primary import PrimaryRays, barycentrics
from shadelab.raster.surface import SceneArrays, interpolate, shading_normals
from shadelab.scene import Scene

__all__ = ["GBuffer", "Pixels", "CHANNELS", "CHANNEL_SPECS", "ChannelSpec", "UndeclaredChannelError"]


@dataclass(frozen=True)
class ChannelSpec:
    """One derived channel: ``components`` C of ``[B, H, W, C]``, its ``frame``, and what it holds."""

    name: str
    components: int
    frame: str
    doc: str


CHANNEL_SPECS: dict[str, ChannelSpec] = {s.name: s for s in (
    ChannelSpec("position", 3, "world", "the hit point on the pixel's ray"),
    ChannelSpec("geometric_normal", 3, "world", "the triangle's unit normal, on the side of its vertex normals"),
    ChannelSpec("normal", 3, "world", "the interpolated vertex normal, renormalised"),
    ChannelSpec("shading_normal", 3, "world", "normal after the material's height or normal map (= normal without)"),
    ChannelSpec("tangent", 3, "world", "the interpolated vertex tangent, orthonormalised against shading_normal"),
    ChannelSpec("bitangent", 3, "world", "shading_normal x tangent (right-handed frame)"),
    ChannelSpec("uv", 2, "texture", "interpolated texture coordinates (0 for meshes without them)"),
    ChannelSpec("view", 3, "world", "unit vector from the surface to the eye"),
    ChannelSpec("depth", 1, "camera", "distance from the eye along the ray"),
)}

#: Derived channel name -> number of components.
CHANNELS = {name: s.components for name, s in CHANNEL_SPECS.items()}


class UndeclaredChannelError(KeyError):
    """A restricted G-buffer was asked for a channel outside the ``needs`` it was restricted to."""


class _Channel:
    """A declared channel attribute: ``[B, H, W, C]`` on a GBuffer, ``[N, C]`` on its Pixels."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name
        s = CHANNEL_SPECS[name]
        self.__doc__ = (f"``[B, H, W, {s.components}]`` on a GBuffer, ``[N, {s.components}]`` on its Pixels; "
                        f"{s.frame} frame, the G-buffer's dtype: {s.doc}.")

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return obj[self.name]


class _Channels:
    """The derived channels as attributes (one declaration for GBuffer and Pixels, so IDEs see them)."""

    position = _Channel()
    geometric_normal = _Channel()
    normal = _Channel()
    shading_normal = _Channel()
    tangent = _Channel()
    bitangent = _Channel()
    uv = _Channel()
    view = _Channel()
    depth = _Channel()


@dataclass(frozen=True, eq=False)
class Pixels(_Channels):
    """The foreground of a G-buffer compacted to ``N`` pixels (all cameras together).

    ``index`` ``[N]`` flat indices into ``[B * H * W]``; ``batch`` ``[N]`` the camera of each pixel;
    ``instance`` and ``triangle`` ``[N]``. Channels by attribute or ``px[name]`` are ``[N, C]``.
    """

    gbuffer: "GBuffer"
    index: torch.Tensor
    batch: torch.Tensor
    instance: torch.Tensor
    triangle: torch.Tensor

    @property
    def count(self) -> int:
        return int(self.index.numel())

    def __len__(self) -> int:
        return self.count

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.gbuffer._compact(name)


    def material_uv(self) -> torch.Tensor:
        """Texture coordinates ``[N, 2]`` (the G-buffer's dtype) for sampling the scene's material
        textures. Sampling the materials is the G-buffer's service, so this needs no ``uv`` in a
        technique's ``needs``; a kernel that reads uv for its own purposes declares it."""
        return self.gbuffer._compact("uv", check=False)

    def material(self, name: str) -> torch.Tensor:
        """Material parameter ``name`` per pixel ``[N, C]`` (zeros where an object's model lacks it)."""
        return self.gbuffer._material_compact(name)

    def scatter(self, values: torch.Tensor, fill: float = 0.0) -> torch.Tensor:
        """Put ``[N, C]`` (or ``[N]``) values back into a ``[B, H, W, C]`` (``[B, H, W]``) image."""
        gb = self.gbuffer
        tail = values.shape[1:]
        out = torch.full((gb.batch_size * gb.height * gb.width, *tail), fill, dtype=values.dtype)
        out.index_copy_(0, self.index, values)
        return out.reshape(gb.batch_size, gb.height, gb.width, *tail)

    def objects(self) -> Iterator[tuple[int, torch.Tensor]]:
        """``(instance id, bool mask [N])`` for each object present in the foreground, in id order. The
        objects are counted (``bincount``), not sorted out of the ids; where one object is present its
        mask is every pixel, without a comparison."""
        if self.count == 0:
            return
        present = torch.bincount(self.instance).nonzero().flatten().tolist()
        if len(present) == 1:
            yield int(present[0]), torch.ones(self.count, dtype=torch.bool)
            return
        for k in present:
            yield int(k), self.instance == k


@dataclass(frozen=True, eq=False)
class GBuffer(_Channels):
    """A batched G-buffer (PyTorch3D's ``Fragments`` is the model). See the module docstring.

    Stored: ``mask`` ``[B, H, W]`` bool and, for the foreground's ``N`` pixels in flat order, their
    global faces and exact float64 barycentrics and ray distances. ``instance_id``, ``triangle_id``
    ``[B, H, W]`` int64 (-1 on the background; the triangle index is local to its instance) and
    ``barycentric`` ``[B, H, W, 3]`` float64 (0 on the background) are images built from them on
    first access; derived channels are attributes (``gb.normal``) computed on first access.
    """

    scene: Scene
    width: int
    height: int
    mask: torch.Tensor
    dtype: torch.dtype = torch.float32
    _fg: torch.Tensor = field(default=None, repr=False)          # flat foreground indices [N] (sorted)
    _face: torch.Tensor = field(default=None, repr=False)        # [N] global face indices
    _bary_fg: torch.Tensor = field(default=None, repr=False)     # [N, 3] float64 barycentrics
    _ray_t: torch.Tensor = field(default=None, repr=False)       # [N] float64 hit distances
    _primary: PrimaryRays | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)
    _allowed: frozenset | None = field(default=None, repr=False)  # restricted(): the declared channels

    @classmethod
    def assemble(cls, scene: Scene, width: int, height: int, gid: torch.Tensor, dtype: torch.dtype = torch.float32,
                 arrays: SceneArrays | None = None, hits: tuple[torch.Tensor, torch.Tensor] | None = None) -> "GBuffer":
        """A GBuffer from global face ids per pixel ``[B, H, W]`` (-1 background); ``hits``: the float64
        distances ``[N]`` and barycentrics ``[N, 3]`` of the foreground when already known, otherwise
        computed as :func:`shadelab.raster.rasterize.rasterize` computes them (:class:`PrimaryRays`),
        so a G-buffer rebuilt from cached ids equals the rasterised one."""
        arrays = arrays or SceneArrays.of(scene)
        mask = gid >= 0
        fg = mask.reshape(-1).nonzero().squeeze(1)
        face = gid.reshape(-1)[fg]
        rays = None
        if hits is None:
            rays = PrimaryRays.of(scene.cameras, width, height, arrays.vertices, arrays.faces)
            t, u, v = rays.hits(*rays.coords(fg), face)
            hits = (t, barycentrics(u, v))
        return cls.from_hits(scene, width, height, mask, fg, face, hits[0], hits[1], dtype, arrays, rays)

    @classmethod
    def from_hits(cls, scene: Scene, width: int, height: int, mask: torch.Tensor, fg: torch.Tensor,
                  face: torch.Tensor, t: torch.Tensor, bary: torch.Tensor, dtype: torch.dtype = torch.float32,
                  arrays: SceneArrays | None = None, rays: PrimaryRays | None = None) -> "GBuffer":
        """A GBuffer from its foreground: ``mask`` ``[B, H, W]``, flat indices ``fg`` ``[N]`` (sorted),
        global faces ``[N]``, float64 distances ``t`` ``[N]`` and barycentrics ``[N, 3]``."""
        gb = cls(scene=scene, width=width, height=height, mask=mask, dtype=dtype, _fg=fg, _face=face,
                 _bary_fg=bary, _ray_t=t, _primary=rays)
        gb.__dict__["_arrays"] = arrays or SceneArrays.of(scene)
        return gb

    def _image(self, key: str, build) -> torch.Tensor:
        if ("stored", key) not in self._cache:
            self._cache[("stored", key)] = build()
        return self._cache[("stored", key)]

    @property
    def instance_id(self) -> torch.Tensor:
        """``[B, H, W]`` int64: the object of each pixel (-1 on the background)."""
        return self._image("instance_id", lambda: self._fill(self._pixels.instance, -1))

    @property
    def triangle_id(self) -> torch.Tensor:
        """``[B, H, W]`` int64: the triangle of each pixel, local to its object (-1 on the background)."""
        return self._image("triangle_id", lambda: self._fill(self._pixels.triangle, -1))

    @property
    def barycentric(self) -> torch.Tensor:
        """``[B, H, W, 3]`` float64: the exact barycentrics of each pixel's hit (0 on the background)."""
        return self._image("barycentric", lambda: self._pixels.scatter(self._bary_fg))

    def _fill(self, values: torch.Tensor, fill: int) -> torch.Tensor:
        out = torch.full((self.batch_size * self.height * self.width,), fill, dtype=values.dtype)
        out.index_copy_(0, self._fg, values)
        return out.reshape(self.shape)

    @property
    def _rays(self) -> PrimaryRays:
        if self._primary is not None:
            return self._primary
        return self._image("rays", lambda: PrimaryRays.of(self.scene.cameras, self.width, self.height,
                                                          self._arrays.vertices, self._arrays.faces))

    @property
    def _ray_o(self) -> torch.Tensor:
        return self._rays.origins

    @property
    def _ray_d(self) -> torch.Tensor:
        def build():
            rays = self._rays
            return rays.directions(*rays.coords(self._fg))
        return self._image("ray_d", build)

    @property
    def batch_size(self) -> int:
        return int(self.mask.shape[0])

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.batch_size, self.height, self.width)

    @property
    def computed(self) -> set[str]:
        """Names of the derived channels computed so far (for tests of laziness)."""
        return {k[1] for k in self._cache if k[0] == "compact64"}

    # ----------------------------------------------------------------------------------- compact

    @functools.cached_property
    def _arrays(self) -> SceneArrays:
        return SceneArrays.of(self.scene)

    @functools.cached_property
    def _pixels(self) -> Pixels:
        a = self._arrays
        inst = a.face_instance[self._face]
        tri = self._face - a.face_offsets[inst]
        batch = self._fg // (self.height * self.width)
        return Pixels(self, self._fg, batch, inst, tri)

    def pixels(self) -> Pixels:
        """The foreground compacted to ``[N, C]``; ``.scatter`` puts results back."""
        return self._pixels

    def _interp64(self, per_vertex: torch.Tensor) -> torch.Tensor:
        return interpolate(self._arrays, self._face, self._bary_fg, per_vertex)

    def _derive(self, name: str) -> torch.Tensor:
        """Channel ``name`` on the compacted foreground, float64 ``[N, C]`` (see :mod:`shadelab.raster.surface`)."""
        a = self._arrays
        if name == "position":
            return self._interp64(a.vertices)
        if name == "geometric_normal":
            return a.face_normals[self._face]
        if name == "normal":
            return unit(self._interp64(a.normals))
        if name == "shading_normal":
            if not any(a.has_bump):
                return self._compact64("normal")
            return shading_normals(self.scene, a, self._face, self._compact64("normal"),
                                   self._interp64(a.tangents), self._compact64("uv"))
        if name == "tangent":
            return tangent_frame(self._compact64("shading_normal"), self._interp64(a.tangents))[0]
        if name == "bitangent":
            return torch.linalg.cross(self._compact64("shading_normal"), self._compact64("tangent"))
        if name == "uv":
            return self._interp64(a.uvs)
        if name == "view":
            return -self._ray_d
        if name == "depth":
            return self._ray_t[:, None]
        raise KeyError(f"unknown G-buffer channel {name!r}; known: {', '.join(CHANNELS)}")

    def _compact64(self, name: str) -> torch.Tensor:
        key = ("compact64", name)
        if key not in self._cache:
            self._cache[key] = self._derive(name)
        return self._cache[key]

    def restricted(self, needs: Sequence[str]) -> "GBuffer":
        """This G-buffer (sharing its cache) that raises :class:`UndeclaredChannelError` when asked for a
        channel outside ``needs``. Channels that a declared one is derived from stay internal."""
        unknown = sorted(set(needs) - set(CHANNELS))
        if unknown:
            raise KeyError(f"unknown G-buffer channel(s) {', '.join(unknown)}; known: {', '.join(CHANNELS)}")
        return replace(self, _allowed=frozenset(needs))

    def _check(self, name: str) -> None:
        if name not in CHANNELS:
            raise KeyError(f"unknown G-buffer channel {name!r}; known: {', '.join(CHANNELS)}")
        if self._allowed is not None and name not in self._allowed:
            raise UndeclaredChannelError(
                f"G-buffer channel {name!r} was read but not declared in needs ({', '.join(sorted(self._allowed))})")

    def _compact(self, name: str, check: bool = True) -> torch.Tensor:
        if check:
            self._check(name)
        key = ("compact", name)
        if key not in self._cache:
            self._cache[key] = self._compact64(name).to(self.dtype)
        return self._cache[key]

    def _material_compact(self, name: str) -> torch.Tensor:
        key = ("material", name)
        if key not in self._cache:
            px = self._pixels
            uv = self._compact64("uv") if any(o.material.is_textured for o in self.scene.objects) else None
            channels = None
            parts = []
            for k, sel in px.objects():
                mat = self.scene.objects[k].material
                if name in mat.params:
                    vals = mat.sample(name, None if uv is None else uv[sel], int(sel.sum()))
                    channels = vals.shape[-1]
                    parts.append((sel, vals))
            if channels is None:
                raise KeyError(f"no object of the scene has a material parameter {name!r}")
            out = torch.zeros(px.count, channels, dtype=F64)
            for sel, vals in parts:
                out[sel] = vals.to(F64)
            self._cache[key] = out.to(self.dtype)
        return self._cache[key]

    # ------------------------------------------------------------------------------------ images

    def channel(self, name: str) -> torch.Tensor:
        """Derived channel ``name`` as ``[B, H, W, C]`` (zero on the background)."""
        self._check(name)
        key = ("image", name)
        if key not in self._cache:
            self._cache[key] = self._pixels.scatter(self._compact(name))
        return self._cache[key]

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.channel(name)

    def material(self, name: str) -> torch.Tensor:
        """Material parameter ``name`` at every pixel ``[B, H, W, C]`` (zero where absent)."""
        return self._pixels.scatter(self._material_compact(name))

    def interpolate(self, per_vertex: torch.Tensor | Sequence[torch.Tensor]) -> torch.Tensor:
        """Interpolate per-vertex values with the exact barycentrics: ``[B, H, W, C]``.

        ``per_vertex``: one ``[V_k, C]`` tensor per object, or one ``[sum V_k, C]`` tensor of all
        objects' vertices in scene order. The result has ``per_vertex``'s dtype.
        """
        values = per_vertex if isinstance(per_vertex, torch.Tensor) else torch.cat(list(per_vertex))
        if values.shape[0] != self._arrays.vertices.shape[0]:
            raise ValueError(f"expected values for {self._arrays.vertices.shape[0]} vertices, got {values.shape[0]}")
        squeeze = values.ndim == 1
        v = values[:, None] if squeeze else values
        out = self._pixels.scatter(self._interp64(v).to(values.dtype))
        return out[..., 0] if squeeze else out

    def interpolate_compact(self, per_vertex: torch.Tensor) -> torch.Tensor:
        """As :meth:`interpolate`, on the compacted foreground ``[N, C]``."""
        return self._interp64(per_vertex).to(per_vertex.dtype)

    def foreground_barycentric(self) -> torch.Tensor:
        """The exact barycentrics of the compacted foreground's hits ``[N, 3]`` float64 (the weights of
        the corners of ``pixels().triangle``, in that triangle's vertex order), for a kernel that
        interpolates its own per-vertex data block by block instead of through :meth:`interpolate_compact`."""
        return self._bary_fg

    def camera_positions(self) -> torch.Tensor:
        """World-space eye positions ``[B, 3]`` float64."""
        return self._ray_o

    def ray_directions(self) -> torch.Tensor:
        """Unit primary-ray directions of the foreground pixels ``[N, 3]`` float64."""
        return self._ray_d

    def select(self, cameras: Sequence[int]) -> "GBuffer":
        """The G-buffer of a subset of the cameras (same per-camera content)."""
        idx = torch.as_tensor(list(cameras), dtype=torch.long)
        scene = self.scene.with_spec(cameras=[self.scene.spec["cameras"][i] for i in idx.tolist()])
        gid = self._fill(self._face, -1)[idx]
        return GBuffer.assemble(scene, self.width, self.height, gid, self.dtype)
