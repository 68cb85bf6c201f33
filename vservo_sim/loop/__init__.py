"""The control loop of §4 over any plant: periods, stop rules, the trace and the summary; interruption as a status."""
