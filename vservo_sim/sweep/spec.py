"""Which runs a sweep makes, and the start pose of each.

Parameters (each ``NAME=SPEC``):

- ``azimuth_deg``, ``elevation_deg``, ``distance``, ``roll_deg``: the start pose. The camera starts on the sphere
  around the object origin that holds the desired pose: the desired camera turned about the object origin by
  ``Ry(azimuth) Rx(elevation)`` (axes of the desired camera), at ``distance`` from the origin (default: the
  desired one), then rotated by ``roll_deg`` about its own optical axis and moved by ``tx``, ``ty`` (m) along
  its own x and y axes. With none of them the start is the scenario's own.
- ``lambda`` (the gain), ``noise_px``, ``seed`` (the noise seed), ``interaction`` (desired, current, mean).

``--grid NAME=a:b:n`` takes n values from a to b (``numpy.linspace``), ``--grid NAME=v1,v2,...`` those values;
the runs are the Cartesian product. ``--samples NAME=a:b`` draws uniformly in [a, b] and ``NAME=v1,v2,...``
uniformly among the values, ``count`` times (seeded by ``sample_seed``), crossed with the grid.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..geometry import inverse, pose

__all__ = ["SweepError", "SweepSpec", "parse_spec", "POSE_PARAMS", "PARAMS", "start_pose"]

POSE_PARAMS = ("azimuth_deg", "elevation_deg", "distance", "roll_deg", "tx", "ty")
PARAMS = (*POSE_PARAMS, "lambda", "noise_px", "seed", "interaction")
_CATEGORICAL = {"interaction"}
_INTEGER = {"seed"}


class SweepError(InputError):
    """A sweep cannot be made as asked (an unknown parameter, a bad range, ...); the message says which."""


def _values(name: str, spec: str, *, grid: bool) -> list | tuple[float, float]:
    if name not in PARAMS:
        raise SweepError(f"unknown sweep parameter {name!r} (known: {', '.join(PARAMS)})")
    if ":" in spec:
        if name in _CATEGORICAL:
            raise SweepError(f"{name}: expected values v1,v2,..., got the range {spec!r}")
        parts = spec.split(":")
        try:
            nums = [float(p) for p in parts]
        except ValueError as exc:
            raise SweepError(f"{name}={spec}: a range is a:b:n (grid) or a:b (samples)") from exc
        if grid:
            if len(nums) != 3 or nums[2] < 1 or nums[2] != int(nums[2]):
                raise SweepError(f"{name}={spec}: a grid range is a:b:n with n >= 1 values")
            vals = np.linspace(nums[0], nums[1], int(nums[2])).tolist()
            return [int(round(v)) for v in vals] if name in _INTEGER else vals
        if len(nums) != 2:
            raise SweepError(f"{name}={spec}: a sampled range is a:b")
        return (nums[0], nums[1])
    items = [v.strip() for v in spec.split(",") if v.strip()]
    if not items:
        raise SweepError(f"{name}: no values in {spec!r}")
    if name in _CATEGORICAL:
        bad = [v for v in items if v not in ("desired", "current", "mean")]
        if bad:
            raise SweepError(f"interaction: expected desired, current or mean, got {bad}")
        return items
    try:
        return [int(v) if name in _INTEGER else float(v) for v in items]
    except ValueError as exc:
        raise SweepError(f"{name}={spec}: expected numbers") from exc


@dataclass
class SweepSpec:
    """The runs of a sweep: ``params[name]`` holds one value per run (run ``i`` is the i-th of each)."""

    params: dict[str, list] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(next(iter(self.params.values()))) if self.params else 1

    def run(self, i: int) -> dict:
        return {k: v[i] for k, v in self.params.items()}


def parse_spec(grid: list[str], samples: list[str], count: int = 1000, sample_seed: int = 0) -> SweepSpec:
    """The runs for ``--grid`` and ``--samples`` entries (``NAME=SPEC`` strings), see the module docstring."""
    gridded: dict[str, list] = {}
    for entry in grid or []:
        name, _, spec = entry.partition("=")
        gridded[name.strip()] = _values(name.strip(), spec, grid=True)
    sampled: dict[str, list | tuple] = {}
    for entry in samples or []:
        name, _, spec = entry.partition("=")
        if name.strip() in gridded:
            raise SweepError(f"{name.strip()}: given both as --grid and --samples")
        sampled[name.strip()] = _values(name.strip(), spec, grid=False)
    if not gridded and not sampled:
        raise SweepError("nothing to sweep: give --grid NAME=SPEC and/or --samples NAME=SPEC")
    if sampled and count < 1:
        raise SweepError(f"--count: expected a positive number of samples, got {count}")
    rng = np.random.default_rng(sample_seed)
    draws: dict[str, list] = {}
    n_s = count if sampled else 1
    for name, v in sampled.items():
        if isinstance(v, tuple):
            x = rng.uniform(v[0], v[1], n_s)
            draws[name] = [int(round(a)) for a in x] if name in _INTEGER else x.tolist()
        else:
            draws[name] = [v[j] for j in rng.integers(0, len(v), n_s)]
    params: dict[str, list] = {name: [] for name in [*gridded, *draws]}
    for combo in itertools.product(*gridded.values()):
        for j in range(n_s):
            for name, val in zip(gridded, combo):
                params[name].append(val)
            for name in draws:
                params[name].append(draws[name][j])
    return SweepSpec(params)


def start_pose(
    cdMo: np.ndarray, azimuth_deg=0.0, elevation_deg=0.0, distance=None, roll_deg=0.0, tx=0.0, ty=0.0
) -> np.ndarray:
    """``cMo`` of a start on the sphere of the desired pose (see the module docstring).

    The desired camera frame ``cd`` sees the object origin at ``c = cdMo t``; the start camera is ``cd`` turned
    by ``Q = Ry(az) Rx(el)`` about ``c``, moved along the line to ``c`` to ``distance``, rolled about its z, then
    shifted by ``(tx, ty)`` along its own x and y.
    """
    c = cdMo[:3, 3]
    d0 = float(np.linalg.norm(c))
    if not d0 > 0:
        raise SweepError("the desired pose has the object origin at the optical centre: no sphere of starts")
    Ry = pose(thetau=(0.0, np.deg2rad(azimuth_deg), 0.0))[:3, :3]
    Q = Ry @ pose(thetau=(np.deg2rad(elevation_deg), 0.0, 0.0))[:3, :3]
    scale = (d0 if distance is None else float(distance)) / d0
    cdMc = np.eye(4)
    cdMc[:3, :3] = Q @ pose(thetau=(0.0, 0.0, np.deg2rad(roll_deg)))[:3, :3]
    cdMc[:3, 3] = c - scale * (Q @ c) + cdMc[:3, :3] @ np.array([tx, ty, 0.0])
    return inverse(cdMc) @ cdMo
