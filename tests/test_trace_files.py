"""A run's trace names its columns by feature component (a phased run's after their phase too), and
``--trace-format parquet`` writes the same table as Parquet."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from toml_writer import dumps

from vservo_sim.app import cli
from vservo_sim.scenario.scenario import load_scenario

TAIL = ["error_norm", "vx", "vy", "vz", "wx", "wy", "wz", "tx", "ty", "tz", "tux", "tuy", "tuz", "limited"]


def csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_the_ideal_cylinders_trace_names_its_error_columns_by_component(tmp_path):
    """cylinder --ideal: iter, t, then s - s_d as cylinder0.rho1, theta1, rho2, theta2 (Eq. 12), then the rest."""
    out = tmp_path / "o"
    assert cli.main(["run", "cylinder", "--ideal", "--max-iter", "20", "--quiet", "--out", str(out)]) == 0
    header, rows = csv_rows(out / "trace.csv")
    names = ["cylinder0.rho1", "cylinder0.theta1", "cylinder0.rho2", "cylinder0.theta2"]
    assert header == ["iter", "t", *names, "error_norm", *TAIL[1:]]
    assert len(rows) == 21 and header == ["iter", "t", *load_scenario("cylinder").features.labels, *TAIL]


def two_phases(tmp_path: Path) -> Path:
    """A scenario file of two visual phases on the ideal camera: ``points`` (rigid's four points, 6 periods),
    then ``line`` (one line, 6 periods, its first image as s_d)."""
    points = {"type": "points", "points": [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]}
    line = {"type": "line", "point": [0.0, 0.0, 0.0], "direction": [1.0, 0.2, 0.0]}
    desired = {"cMo": {"t": [0.0, 0.0, 1.0], "thetau_deg": [0.0, 0.0, 0.0]}}
    raw = {
        "robot": "ideal", "start": {"cMo": {"t": [0.05, -0.04, 1.3], "thetau_deg": [8.0, -6.0, 25.0]}},
        "task": {"lambda": 1.0, "dt": 0.04},
        "phases": [
            {"name": "points", "type": "visual", "targets": [points], "desired": desired,
             "stop": {"max_iterations": 6}},
            {"name": "line", "type": "visual", "targets": [line], "desired": "start",
             "stop": {"max_iterations": 6}},
        ],
    }  # fmt: skip
    path = tmp_path / "two.toml"
    path.write_text(dumps(raw))
    return path


@pytest.fixture(scope="module")
def phased_outputs(tmp_path_factory):
    """The two-phase run's trace, written by ``run --out`` as CSV and as Parquet."""
    tmp = tmp_path_factory.mktemp("phased")
    sc = two_phases(tmp)
    paths = []
    for fmt in ("csv", "parquet"):
        assert cli.main(["run", str(sc), "--quiet", "--out", str(tmp / fmt), "--trace-format", fmt]) == 0
        paths.append(tmp / fmt / f"trace.{fmt}")
    return paths


def test_a_phased_trace_names_each_phases_features_after_the_phase(phased_outputs):
    """The points' columns, then the line's, each named ``phase.`` + its own phase's component name; a row has
    values in its phase's columns only, and says its phase (the shipped wall_and_corner: tests/test_phases.py)."""
    header, rows = csv_rows(phased_outputs[0])
    first = [f"points.point{k}.{c}" for k in range(4) for c in "XY"]
    second = ["line.line0.rho", "line.line0.theta"]
    assert header == ["iter", "t", *first, *second, *TAIL, "phase"]
    assert [r[-1] for r in rows] == ["points"] * 6 + ["line"] * 7  # a row per twist, and the last observation
    col = {name: header.index(name) for name in first + second}
    for r in rows:
        mine, other = (first, second) if r[-1] == "points" else (second, first)
        assert all(r[col[n]] != "" for n in mine) and all(r[col[n]] == "" for n in other)


def test_the_parquet_trace_is_the_csv_table(phased_outputs):
    """Same columns in the same order, same rows; every number equal to the CSV's (which Python reads back
    exactly), an empty CSV cell a null."""
    header, rows = csv_rows(phased_outputs[0])
    table = pq.read_table(phased_outputs[1])
    assert table.column_names == header and table.num_rows == len(rows) == 13
    cols = table.to_pydict()
    for j, name in enumerate(header):
        for row, value in zip(rows, cols[name]):
            cell = row[j]
            if cell == "":
                assert value is None, (name, row[0])
            elif name == "phase":
                assert value == cell
            else:
                assert value == (int(cell) if name in ("iter", "limited") else float(cell)), (name, row[0])
                assert not (isinstance(value, float) and math.isnan(value))


def test_a_bad_trace_format_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "cylinder", "--ideal", "--out", str(out), "--trace-format", "xlsx"])
    assert exc.value.code == 2 and not out.exists()
    err = capsys.readouterr().err
    assert "--trace-format" in err and "parquet" in err


def test_a_pose_estimated_from_the_image_has_its_error_against_the_truth_in_the_trace(tmp_path):
    """PBVS on the rendered UR5 (issue 22): the trace carries, for each estimated component, the estimate minus the
    exact value of the same frame; an image feature has no such column."""
    import csv

    from vservo_sim.app import cli

    out = tmp_path / "pbvs"
    assert cli.main(["run", "pbvs_ur5", "--quiet", "--max-iter", "4", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "trace.csv")))
    est = [c for c in rows[0] if c.endswith(".estimate_error")]
    assert est == [f"pose0.{c}.estimate_error" for c in ("tx", "ty", "tz", "tux", "tuy", "tuz")]
    errors = [abs(float(rows[i][c])) for i in range(len(rows) - 1) for c in est]
    assert 0 < max(errors) < 0.05  # an estimate: not exact, but within 5 cm / 0.05 rad on this scene
    rigid = tmp_path / "rigid"
    assert cli.main(["run", "rigid", "--quiet", "--max-iter", "2", "--out", str(rigid)]) == 0
    assert not [c for c in next(csv.reader(open(rigid / "trace.csv"))) if c.endswith(".estimate_error")]
