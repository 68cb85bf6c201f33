"""Which runs a sweep makes, and the start pose of each.

Parameters (each ``NAME=SPEC``), one entry each in :data:`PARAMS`:

- ``azimuth_deg``, ``elevation_deg``, ``distance``, ``roll_deg``: the start pose. The camera starts on the sphere
  around the object origin that holds the desired pose: the desired camera turned about the object origin by
  ``Ry(azimuth) Rx(elevation)`` (axes of the desired camera), at ``distance`` from the origin (default: the
  desired one), then rotated by ``roll_deg`` about its own optical axis and moved by ``tx``, ``ty`` (m) along
  its own x and y axes. With none of them the start is the scenario's own.
- ``lambda`` (the gain), ``noise_px``, ``seed`` (the noise seed), ``interaction`` (desired, current, mean): each
  sets one scenario key, and its values are validated by the scenario's own loader.

``--grid NAME=a:b:n`` takes n values from a to b (``numpy.linspace``, a <= b), ``--grid NAME=v1,v2,...`` those
values; the runs are the Cartesian product. ``--samples NAME=a:b`` draws uniformly in [a, b] and
``NAME=v1,v2,...`` uniformly among the values, ``count`` times (seeded by ``sample_seed``), crossed with the
grid. The number of runs is known before anything is drawn: more than :data:`MAX_RUNS` is refused up front.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..geometry import inverse, pose

__all__ = ["SweepError", "SweepSpec", "Param", "parse_spec", "POSE_PARAMS", "PARAMS", "MAX_RUNS", "start_pose"]

#: The most runs of one sweep: its parameters and its table are held in memory (about 1 KiB a run in all).
MAX_RUNS = 5_000_000
#: ``--sample-seed`` is a seed of numpy's generator: an integer in [0, 2**63 - 1].
MAX_SEED = 2**63 - 1
_BYTES_PER_RUN = 1024


@dataclass(frozen=True)
class Param:
    """A sweep parameter: how its values are read (``kind``: float, int or choice) and where they go.

    ``key`` is the scenario key it sets (a single run, the validation) and ``batch`` the keyword of
    :func:`vservo_sim.sim.batch.run_batch`; a start-pose parameter has neither (it is a keyword of
    :func:`start_pose`); its values must lie in ``bounds`` (a scenario key's are the schema's). ``positive``:
    values must be > 0. ``unit`` and ``meaning`` are what ``sweep --help`` says of it.
    """

    name: str
    kind: str = "float"
    key: str | None = None
    batch: str | None = None
    positive: bool = False
    bounds: tuple[float, float] | None = None
    unit: str = ""
    meaning: str = ""

    def describe(self) -> str:
        """``name (unit): meaning`` (what ``sweep --help`` lists)."""
        unit = f" ({self.unit})" if self.unit else ""
        sets = f"; sets {self.key}" if self.key else ""
        return f"{self.name}{unit}: {self.meaning}{sets}"


#: Every sweep parameter, in the order of the table's columns. Adding one is one entry here.
PARAMS: dict[str, Param] = {
    p.name: p
    for p in (
        Param("azimuth_deg", bounds=(-360.0, 360.0), unit="deg",
              meaning="start turned about the object origin, about the desired camera's y axis"),
        Param("elevation_deg", bounds=(-360.0, 360.0), unit="deg",
              meaning="start turned about the object origin, about the desired camera's x axis"),
        Param("distance", positive=True, bounds=(0.0, 100.0), unit="m",
              meaning="start's distance from the object origin (default: the desired pose's)"),
        Param("roll_deg", bounds=(-360.0, 360.0), unit="deg", meaning="start rotated about its own optical axis"),
        Param("tx", bounds=(-100.0, 100.0), unit="m", meaning="start moved along its own x axis"),
        Param("ty", bounds=(-100.0, 100.0), unit="m", meaning="start moved along its own y axis"),
        Param("lambda", key="task.lambda", batch="lam", unit="1/s", meaning="the gain (Eq. 44)"),
        Param("noise_px", key="perturbations.noise_px", batch="noise_px", unit="px",
              meaning="Gaussian noise on the features, sigma"),
        Param("seed", "int", key="seed", batch="seed", meaning="the noise seed (an integer)"),
        Param("interaction", "choice", key="task.interaction", batch="interaction",
              meaning="the L of the control law: desired, current or mean"),
    )
}
POSE_PARAMS = tuple(n for n, p in PARAMS.items() if p.key is None)


class SweepError(InputError):
    """A sweep cannot be made as asked (an unknown parameter, a bad range, ...); the message says which."""


def _number(name: str, spec: str, text: str, kind: str) -> float | int:
    try:
        x = float(text)
    except ValueError:
        raise SweepError(f"{name}={spec}: {text.strip()!r} is not a number") from None
    if not math.isfinite(x):
        raise SweepError(f"{name}={spec}: {text.strip()!r} is not a finite number")
    if kind == "int":
        if x != int(x):
            raise SweepError(f"{name}={spec}: {text.strip()!r} is not an integer")
        return int(x)
    return x


@dataclass(frozen=True)
class _Entry:
    """One ``NAME=SPEC``: a range (``lo``, ``hi``, ``n`` values for a grid) or a list of values."""

    name: str
    spec: str
    values: list | None = None
    lo: float = 0.0
    hi: float = 0.0
    n: int = 0

    @property
    def size(self) -> int:
        return len(self.values) if self.values is not None else self.n

    @property
    def checks(self) -> list:
        """The values to validate: each listed value, or a range's two ends (the schema's bounds are intervals,
        so a range whose ends pass holds no value that fails)."""
        if self.values is not None:
            return list(dict.fromkeys(self.values))
        ends = [self.lo, self.hi]
        if PARAMS[self.name].kind == "int":
            ends = [int(round(v)) for v in ends]
        return list(dict.fromkeys(ends))

    def grid(self) -> list:
        if self.values is not None:
            return self.values
        vals = np.linspace(self.lo, self.hi, self.n).tolist()
        return [int(round(v)) for v in vals] if PARAMS[self.name].kind == "int" else vals


def _entry(text: str, *, grid: bool) -> _Entry:
    name, _, spec = text.partition("=")
    name = name.strip()
    if name not in PARAMS:
        raise SweepError(f"unknown sweep parameter {name!r} (known: {', '.join(PARAMS)})")
    p = PARAMS[name]
    if ":" in spec:
        if p.kind == "choice":
            raise SweepError(f"{name}: expected values v1,v2,..., got the range {spec!r}")
        parts = spec.split(":")
        if len(parts) != (3 if grid else 2):
            raise SweepError(f"{name}={spec}: a grid range is a:b:n, a sampled range a:b")
        lo, hi = (_number(name, spec, t, "float") for t in parts[:2])
        if lo > hi:
            raise SweepError(f"{name}={spec}: a range a:b needs a <= b (got {lo:g} > {hi:g})")
        n = 0
        if grid:
            n = _number(name, spec, parts[2], "float")
            if n < 1 or n != int(n):
                raise SweepError(f"{name}={spec}: a grid range is a:b:n with a whole number n >= 1 of values")
            if n > MAX_RUNS:
                raise SweepError(f"{name}={spec}: {n:g} values; a sweep makes at most {MAX_RUNS:,} runs")
            n = int(n)
        entry = _Entry(name, spec, None, lo, hi, n)
    else:
        items = [v.strip() for v in spec.split(",") if v.strip()]
        if not items:
            raise SweepError(f"{name}: no values in {spec!r}")
        if p.kind == "choice":
            entry = _Entry(name, spec, items)
        else:
            entry = _Entry(name, spec, [_number(name, spec, v, p.kind) for v in items])
    if p.positive and any(v <= 0 for v in entry.checks):
        raise SweepError(f"{name}={spec}: expected values > 0")
    if p.bounds is not None and any(not p.bounds[0] <= v <= p.bounds[1] for v in entry.checks):
        raise SweepError(f"{name}={spec}: expected values in [{p.bounds[0]:g}, {p.bounds[1]:g}]")
    return entry


@dataclass
class SweepSpec:
    """The runs of a sweep: ``params[name]`` holds one value per run (run ``i`` is the i-th of each).

    ``checks[name]`` are the values of a parameter to validate against the scenario (see :func:`parse_spec`).
    """

    params: dict[str, list] = field(default_factory=dict)
    checks: dict[str, list] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(next(iter(self.params.values()))) if self.params else 1

    def run(self, i: int) -> dict:
        return {k: v[i] for k, v in self.params.items()}


def parse_spec(grid: list[str], samples: list[str], count: int = 1000, sample_seed: int = 0) -> SweepSpec:
    """The runs for ``--grid`` and ``--samples`` entries (``NAME=SPEC`` strings), see the module docstring.

    Raises:
        SweepError: a bad entry, a bad ``count`` or ``sample_seed``, or more than :data:`MAX_RUNS` runs (refused
            before anything is drawn).
    """
    gridded = {e.name: e for e in (_entry(t, grid=True) for t in grid or [])}
    if len(gridded) != len(grid or []):
        raise SweepError("--grid: a parameter is given twice")
    sampled: dict[str, _Entry] = {}
    for text in samples or []:
        e = _entry(text, grid=False)
        if e.name in gridded:
            raise SweepError(f"{e.name}: given both as --grid and --samples")
        if e.name in sampled:
            raise SweepError(f"--samples: {e.name} is given twice")
        sampled[e.name] = e
    if not gridded and not sampled:
        raise SweepError("nothing to sweep: give --grid NAME=SPEC and/or --samples NAME=SPEC")
    if sampled and not 1 <= count <= MAX_RUNS:
        raise SweepError(f"--count: expected a number of samples from 1 to at most {MAX_RUNS:,}, got {count}")
    if not 0 <= sample_seed <= MAX_SEED:
        raise SweepError(f"--sample-seed: expected an integer in [0, 2**63 - 1], got {sample_seed}")
    n_s = count if sampled else 1
    size = math.prod(e.size for e in gridded.values()) * n_s
    if size > MAX_RUNS:
        raise SweepError(
            f"--grid/--samples: {size:,} runs (about {size * _BYTES_PER_RUN / 2**30:,.1f} GiB); a sweep makes at "
            f"most {MAX_RUNS:,} runs: split it"
        )
    rng = np.random.default_rng(sample_seed)
    draws: dict[str, list] = {}
    for name, e in sampled.items():
        if e.values is None:
            x = rng.uniform(e.lo, e.hi, n_s)
            draws[name] = [int(round(a)) for a in x] if PARAMS[name].kind == "int" else x.tolist()
        else:
            draws[name] = [e.values[j] for j in rng.integers(0, len(e.values), n_s)]
    axes = {name: e.grid() for name, e in gridded.items()}
    params: dict[str, list] = {name: [] for name in [*axes, *draws]}
    for combo in itertools.product(*axes.values()):
        for j in range(n_s):
            for name, val in zip(axes, combo):
                params[name].append(val)
            for name in draws:
                params[name].append(draws[name][j])
    checks = {e.name: e.checks for e in [*gridded.values(), *sampled.values()]}
    return SweepSpec(params, checks)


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
