"""The tests' process settings, once, as the ``vservo-sim`` command makes them (vservo_sim.app.process)."""

import sys
from pathlib import Path

from vservo_sim.app.process import configure

configure()

# the studies (studies/*.py) are scripts of the repository, not of the package: importable from the tests
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
