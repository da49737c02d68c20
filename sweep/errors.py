"""Exceptions of the sweep (the CLI prints each as one line, like the bench's own).

    hil.errors.HilError
     +-- SweepError          the sweep could not run (no cluster, unwritable folder, ...)
     +-- hil.errors.ConfigError
          +-- SweepFileError a bad sweep file, named with its table and key
"""

from __future__ import annotations

from hil.errors import ConfigError, HilError


class SweepError(HilError):
    """The sweep could not run as asked."""


class SweepFileError(ConfigError):
    """A sweep file that cannot be run: unknown option, empty list, wrong type, ..."""
