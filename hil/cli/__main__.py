"""``python -m hil.cli``: the same as ``hil-run``."""

from hil.cli import console

console()
