"""Subcommands of the ``voxmocap`` command line, one module each (see ``voxmocap.cli``)."""
