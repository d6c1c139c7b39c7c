"""Rasterisation: the GBuffer type, the visibility pass (pyrender, in gl.py), surface points."""
