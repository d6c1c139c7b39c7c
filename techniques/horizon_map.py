"""horizon_map: Sloan & Cohen's interactive horizon mapping (survey §6.4.2, [70], after Max 1988).

The survey (§6.4.2): "The technique proposed by Sloan and Cohen [70] samples the height of the horizon at
a number of positions and stores these heights in texture maps. When rendering the bump map they
transform the light position into a height value, and use per-pixel operations to perform the
comparison between the stored per-pixel height values and the light source height value." It shades
Eq. 8 (point and directional lights) with the exact BRDF of the scene (techniques/common.direct_delta,
the hemisphere rule of shadelab/brdf/shading.py) times this visibility.

Precompute (reads geometry and materials only, never lights: dynamic lighting): the height field of
every ``heightfield`` object (its own mesh grid) or height-mapped ``plane`` (techniques/_horizon.py);
for each texel of an ``R x R`` texture (``resolution``) and each of K = ``azimuths`` directions
phi_k = 2 pi k / K in the (u, v) plane, the horizon elevation: the steepest elevation to any height-field
sample along that azimuth (marched every half grid cell to the edge of the square). Stored as
sin(elevation) in ``precision`` (the paper's 8-bit textures by default: unorm over [-1, 1]), K
channels per texel, K bytes per texel at 8 bit.

Shade: per pixel, the light direction in the height field's tangent frame gives an azimuth and an
elevation; the stored horizon is interpolated linearly between the two nearest stored azimuths (the
paper's piecewise-linear basis textures) and bilinearly over texels (clamp to edge); the light is
visible where sin(light elevation) exceeds it. The comparison is hard (a step; Sloan & Cohen also
offered a soft ramp, which we do not use: a step is what the reference's shadow rays give). Pixels of
other objects get no shadow from this technique, and other objects cast none on the height field (its
subject is the height field, DESIGN.md). A point light is tested by its direction alone, as a distant
one (the paper's assumption): a point light nearer than the horizon's occluder is wrongly shadowed.

Storage: ``azimuths`` bytes per texel at 8 bit (scripts/repro_horizon_storage.py compares it with
horizon_ellipse's 5 coefficients at equal bytes).
"""

from __future__ import annotations

from dataclasses import dataclass


from shadelab.brdf.texture import PRECISIONS
from shadelab.schema import Integer, String

from ._horizon import HorizonTechnique, horizon_tables, horizon_visibility_fn
from .common import direct_delta
from .registry import param, register


@dataclass(frozen=True)
class Params:
    azimuths: int = param(16, Integer(ge=2, le=256), "K horizon directions per texel")
    resolution: int = param(64, Integer(ge=2, le=4096), "horizon texture side (texels)")
    precision: str = param("8bit", String(PRECISIONS), "storage of sin(horizon)")


@register("horizon_map")
class HorizonMap(HorizonTechnique):
    """horizon maps: K horizon elevations per texel of the height field, light elevation against the
    azimuth-interpolated horizon (Sloan & Cohen 2000)"""
    survey = "§6.4.2 [70]"
    Params = Params
    knob = "azimuths"
    extremes = ({"azimuths": 2, "resolution": 2, "precision": "8bit"},
                {"azimuths": 32, "resolution": 4, "precision": "fp16"},
                {"azimuths": 8, "resolution": 8, "precision": "fp32"})

    def precompute(self, scene) -> dict:
        p = self.params
        return horizon_tables(scene, p.azimuths, p.resolution, p.precision)

    def shade(self, gbuffer, scene, state):
        """[B, H, W, 3] radiance in the G-buffer's dtype: exact BRDF x horizon-map visibility."""
        px = gbuffer.pixels()
        return px.scatter(direct_delta(gbuffer, scene, visibility=horizon_visibility_fn(gbuffer, scene, state)))
