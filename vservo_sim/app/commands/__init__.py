"""The subcommands of ``vservo-sim``, one module each: :mod:`.run`, :mod:`.list`, :mod:`.schema`,
:mod:`.linkage` and :mod:`.replay` (``sweep`` is :mod:`vservo_sim.sweep.command`). Each module's ``cmd_*``
takes the parsed arguments and returns the exit status; :mod:`vservo_sim.app.cli` imports only the one it runs.
"""
