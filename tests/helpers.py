"""Shared test helpers: seeded random poses, the finite-difference comparison, and waits on an event that fail
loudly at a deadline (a test never sleeps and hopes)."""

from __future__ import annotations

import select
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vservo_sim.features import Feature, numerical_interaction
from vservo_sim.geometry import pose
from vservo_sim.scenario.scenario import SCENARIO_DIR


def random_pose(rng: np.random.Generator, depth=(0.8, 3.0), lateral=0.4, max_angle_deg=35.0) -> np.ndarray:
    """A pose cMo with the object origin in front of the camera, near the optical axis."""
    t = [rng.uniform(-lateral, lateral), rng.uniform(-lateral, lateral), rng.uniform(*depth)]
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.deg2rad(rng.uniform(0, max_angle_deg))
    return pose(t, axis * angle)


def assert_measured_interaction_matches_fd(feature: Feature, cMo: np.ndarray, L=None, rtol=1e-6, h=1e-6) -> None:
    """What a controller computes from the image, ``interaction_from(s, **terms)`` with ``s`` the features seen
    at ``cMo`` and their 3D terms (or the given ``L``), is the finite-difference ``s_dot = L T_S`` at ``cMo``."""
    if L is None:
        L = feature.interaction_from(feature.project(cMo), **feature.terms(cMo))
    L_fd = numerical_interaction(feature, cMo, h=h)
    err = np.abs(L - L_fd).max() / max(1.0, np.abs(L_fd).max())
    assert err < rtol, f"{feature.describe()}: max |L(s, terms) - L_fd| / scale = {err:.3g}\nL=\n{L}\nL_fd=\n{L_fd}"


def assert_interaction_matches_fd(feature: Feature, cMo: np.ndarray, rtol=1e-6, h=1e-6) -> None:
    """L equals the central finite difference of project() to a relative ``rtol`` (of the largest entry)."""
    L = feature.interaction(cMo)
    L_fd = numerical_interaction(feature, cMo, h=h)
    scale = max(1.0, np.abs(L_fd).max())
    err = np.abs(L - L_fd).max() / scale
    assert err < rtol, f"{feature.describe()}: max |L - L_fd| / scale = {err:.3g}\nL=\n{L}\nL_fd=\n{L_fd}"


#: How often :func:`wait_until` looks again (s).
POLL = 0.02


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Return once ``condition()`` holds; fail naming ``what`` when it does not within ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"still not {what} after {timeout:g} s")
        time.sleep(POLL)


def read_line(proc: subprocess.Popen, timeout: float) -> str:
    """The next line (stripped) the child writes to its text-mode stdout pipe; fail, with its exit status and
    stderr, when it ends first or says nothing within ``timeout`` s."""
    if not select.select([proc.stdout], [], [], timeout)[0]:
        raise AssertionError(f"the child {proc.args[:4]} said nothing within {timeout:g} s")
    line = proc.stdout.readline()
    if not line:
        err = proc.stderr.read() if proc.stderr is not None else ""
        raise AssertionError(f"the child {proc.args[:4]} ended (exit {proc.wait(30)}) before a line: {err}")
    return line.strip()


def edited(tmp_path: Path, name: str, old: str, new: str, filename: str | None = None) -> Path:
    """The shipped scenario ``name`` with its first ``old`` replaced by ``new``, written in ``tmp_path``."""
    text = (SCENARIO_DIR / f"{name}.toml").read_text()
    assert old in text, f"{old!r} is not in {name}.toml"
    p = tmp_path / (filename or f"{name}.toml")
    p.write_text(text.replace(old, new, 1))
    return p
