"""vservo-sim: visual servoing after Chaumette, Rives and Espiau (1993).

The folders are docs/design.md's layers. The maths: :mod:`vservo_sim.geometry`, :mod:`vservo_sim.features`
(interaction matrices, §2), :mod:`vservo_sim.linkage` (virtual linkages, §3), :mod:`vservo_sim.control` (the task
function, §4) and :mod:`vservo_sim.pinhole` (the camera model). The scenario layer: :mod:`vservo_sim.scenario`
(schema, files, the task and the plant of a scenario). The loop: :mod:`vservo_sim.loop`. The simulators and
their tools: :mod:`vservo_sim.sim` and :mod:`vservo_sim.robots` (MuJoCo and Pinocchio), :mod:`vservo_sim.vision`
(OpenCV extraction), :mod:`vservo_sim.record` (Rerun), :mod:`vservo_sim.report`, :mod:`vservo_sim.sweep`. The
application: :mod:`vservo_sim.app` (the command line).
"""

__all__ = ["__version__"]


def __getattr__(name: str):
    """``__version__``, read from the installed metadata on first use: importing the package stays cheap, so the
    command's start-up (whose signals ``vservo_sim.app.cli.main`` holds) begins as early as it can."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("vservo-sim")
        except PackageNotFoundError:  # a source tree that was not installed
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
