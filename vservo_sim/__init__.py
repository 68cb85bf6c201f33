"""vservo-sim: visual servoing after Chaumette, Rives and Espiau (1993).

Subpackages and modules (docs/design.md has the map and the data flow): :mod:`vservo_sim.features`
(interaction matrices, §2), :mod:`vservo_sim.linkage` (virtual linkages, §3), :mod:`vservo_sim.task` (the task
function, §4), :mod:`vservo_sim.schema` and :mod:`vservo_sim.scenario` (scenario files), :mod:`vservo_sim.runner`
(the control loop), :mod:`vservo_sim.plants` (which plant runs a scenario), :mod:`vservo_sim.sim` and
:mod:`vservo_sim.robots` (the ideal camera, the UR5 and the cart in MuJoCo and Pinocchio), :mod:`vservo_sim.vision`
(OpenCV extraction), :mod:`vservo_sim.record` (Rerun), :mod:`vservo_sim.commands` and :mod:`vservo_sim.cli`
(the command line).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vservo-sim")
except PackageNotFoundError:  # a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
