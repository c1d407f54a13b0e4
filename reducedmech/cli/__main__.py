"""``python -m reducedmech.cli``: the command line."""

from . import entry

entry()
