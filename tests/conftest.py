"""The tests' process settings, once, as the ``vservo-sim`` command makes them (vservo_sim.process)."""

from vservo_sim.process import configure

configure()
