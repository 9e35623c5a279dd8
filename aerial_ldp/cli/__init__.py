"""The ``aerial-ldp`` command line (a click group, one module per subcommand)."""
