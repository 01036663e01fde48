"""Subcommands of the ``milpgrasp`` command (see :mod:`milpgrasp.cli`)."""
