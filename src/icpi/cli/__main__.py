"""``python -m icpi.cli``: the `icpi` console script."""

from icpi.cli.main import entry_point

entry_point()
