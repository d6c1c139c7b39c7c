"""The BRDF models of DESIGN.md, one module family shared by techniques, tables and the reference."""

from .catalog import LAFORTUNE_LOBE, MODELS, ParamSpec

__all__ = ["MODELS", "LAFORTUNE_LOBE", "ParamSpec"]
