"""Lighting: point, directional, rect and environment lights; SH; environment maps."""
