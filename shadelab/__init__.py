"""shadelab: the real-time shading techniques of Kautz's 2003 survey, measured against a reference.

The public surface (DESIGN.md's data path)::

    import shadelab as sl
    scene = sl.load_scene("configs/scenes/teapot_sky.yaml")   # or a dict
    gb = sl.rasterize(scene, width=256, height=256)           # GBuffer, batched over scene.cameras
"""

from .errors import ConfigError, ShadelabError
from .scene import Scene, load_scene
from .raster import CHANNELS, GBuffer, rasterize

__version__ = "0.1.0"

__all__ = ["ConfigError", "ShadelabError", "Scene", "load_scene", "GBuffer", "rasterize", "CHANNELS"]
