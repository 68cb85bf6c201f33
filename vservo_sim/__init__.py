"""vservo-sim: visual servoing after Chaumette, Rives and Espiau (1993).

The Python API (docs/python.md), importable from here::

    import vservo_sim as vs

    sc = vs.load("cylinder").replace({"task.interaction": "mean"})
    r = vs.run(sc, ideal=True)            # a RunResult: r.t, r.s, r.s_d, r.e, r.labels, r.T_S, r.cMo, r.status
    table = vs.sweep_table(sc, grid=["azimuth_deg=-40:40:9"])   # a pyarrow.Table (table.to_pandas())

:func:`load`, :func:`from_dict`, :func:`scenarios`, :func:`run`, :func:`batch_table` and :func:`sweep_table` are
:mod:`vservo_sim.api`'s; :class:`Scenario`, :class:`RunResult`, :class:`SecondaryTask`, :class:`GeneralCost`,
:class:`InputError` and :class:`ScenarioError` the classes they take and give. Each is imported on first use:
``import vservo_sim`` stays cheap (the command's start-up, whose signals ``vservo_sim.app.cli.main`` holds,
begins as early as it can).

The folders are docs/design.md's layers. The maths: :mod:`vservo_sim.geometry`, :mod:`vservo_sim.features`
(interaction matrices, §2), :mod:`vservo_sim.linkage` (virtual linkages, §3), :mod:`vservo_sim.control` (the task
function, §4) and :mod:`vservo_sim.pinhole` (the camera model). The scenario layer: :mod:`vservo_sim.scenario`
(schema, files, the task and the plant of a scenario). The loop: :mod:`vservo_sim.loop`. The simulators and
their tools: :mod:`vservo_sim.sim` and :mod:`vservo_sim.robots` (MuJoCo and Pinocchio), :mod:`vservo_sim.vision`
(OpenCV extraction), :mod:`vservo_sim.record` (Rerun), :mod:`vservo_sim.report`, :mod:`vservo_sim.sweep`. The
application: :mod:`vservo_sim.app` (the command line).
"""

#: Each name of the top-level API -> the module that defines it (imported on first use).
_LAZY = {
    "load": "vservo_sim.api",
    "from_dict": "vservo_sim.api",
    "scenarios": "vservo_sim.api",
    "run": "vservo_sim.api",
    "batch_table": "vservo_sim.api",
    "sweep_table": "vservo_sim.api",
    "Scenario": "vservo_sim.scenario.scenario",
    "ScenarioError": "vservo_sim.scenario.scenario",
    "RunResult": "vservo_sim.loop.run_result",
    "SecondaryTask": "vservo_sim.control.task",
    "GeneralCost": "vservo_sim.control.task",
    "InputError": "vservo_sim.errors",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    """A name of the API, imported on first use; ``__version__``, read from the installed metadata on first use:
    importing the package stays cheap."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("vservo-sim")
        except PackageNotFoundError:  # a source tree that was not installed
            value = "0.0.0+unknown"
        globals()["__version__"] = value
        return value
    module = _LAZY.get(name)
    if module is not None:
        import importlib

        value = getattr(importlib.import_module(module), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
