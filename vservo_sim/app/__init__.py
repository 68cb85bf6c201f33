"""The application: the ``vservo-sim`` command, its subcommands, output files and process-wide settings."""
