"""The subcommands of ``vservo-sim``, one module each: :mod:`.run`, :mod:`.list`, :mod:`.schema`,
:mod:`.linkage`, :mod:`.replay` and :mod:`.sweep`. Each module's ``cmd_*``
takes the parsed arguments and returns the exit status; :mod:`vservo_sim.app.cli` imports only the one it runs.
"""
