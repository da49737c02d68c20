"""Exceptions of :mod:`plant_fmu`.

::

    PlantFmuError
     +-- CompilerNotFoundError   no C compiler on this machine
     +-- BuildError              the C compiler rejected the sources
     +-- UnknownModelError       no such model / FMI version
"""

from __future__ import annotations


class PlantFmuError(Exception):
    """Base class of every error raised by :mod:`plant_fmu`."""


class CompilerNotFoundError(PlantFmuError):
    """No C compiler (``$CC``, ``cc`` or ``gcc``) was found."""


class BuildError(PlantFmuError):
    """Compiling or packaging an FMU failed."""


class UnknownModelError(PlantFmuError, ValueError):
    """The model name or FMI version is not one we build."""
