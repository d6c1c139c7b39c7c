"""Errors that name what is wrong and where.

Every error caused by a user's input (a scene file, an experiment file, a mesh, an image) is a
:class:`ConfigError`: its message names the source file, the field (a dotted path such as
``objects[1].material.roughness``) and what was expected, in one line.
"""

from __future__ import annotations


class ShadelabError(Exception):
    """Base class of every error shadelab raises on purpose."""


class ConfigError(ShadelabError, ValueError):
    """Bad input: ``"<source>: <field>: <message>"``.

    Attributes:
        field: dotted path of the offending field ("" for the whole document).
        message: what is wrong with it.
        source: the file it came from, or None for a dict given in Python.
    """

    def __init__(self, field: str, message: str, source: str | None = None):
        self.field = field
        self.message = message
        self.source = source
        where = f"{source}: " if source else ""
        at = f"{field}: " if field else ""
        super().__init__(f"{where}{at}{message}")
