"""The subcommands of ``aerial-ldp paper``, one module each (the group is in :mod:`pipelines.cli`)."""
