"""``vservo-sim sweep`` against hostile input: planted links, tampered folders, values ``run`` refuses, sizes that
cannot fit, a second sweep into the same folder. Each is one line and exit 2, naming what is wrong; nothing is
written through a link and the table never holds a run twice or misses one."""

from __future__ import annotations

import json
import shutil
import tracemalloc
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from vservo_sim.app.cli import main
from vservo_sim.sweep import SweepError, parse_spec
from vservo_sim.sweep import output as sweep_output
from vservo_sim.sweep.run import sweep
from vservo_sim.sweep.spec import MAX_RUNS

GRID = ["roll_deg=0:160:5", "interaction=desired,current"]  # 10 runs, 5 chunks of 2
ARGS = ["sweep", "rigid", "--grid", GRID[0], "--grid", GRID[1], "--chunk", "2", "--workers", "1", "--quiet"]


def _cli(argv: list[str], capsys) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().err.strip()


def _refused(rc: int, err: str, *names: str) -> None:
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("vservo-sim: "), err
    for name in names:
        assert name in err, err


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A whole 10-run sweep folder (5 parts)."""
    out = tmp_path_factory.mktemp("sweep") / "done"
    sweep("rigid", grid=GRID, out=out, chunk=2)
    return out


@pytest.fixture
def folder(finished, tmp_path) -> Path:
    """A copy of the finished sweep, to tamper with."""
    return Path(shutil.copytree(finished, tmp_path / "copy", symlinks=True))


def _sweep_id(folder: Path) -> str:
    return sweep_output.settings_hash(json.loads((folder / "sweep.json").read_text()))


def _resume(folder: Path, capsys) -> tuple[int, str]:
    return _cli([*ARGS, "--out", str(folder), "--resume"], capsys)


def test_resume_of_an_untouched_folder_rebuilds_the_same_table(finished, folder, capsys):
    """--resume on a whole folder runs nothing and gives the table it had."""
    rc, err = _resume(folder, capsys)
    assert rc == 0, err
    assert pq.read_table(folder / "runs.parquet").equals(pq.read_table(finished / "runs.parquet"))


@pytest.mark.parametrize(
    "name", ["parts/chunk-00001.parquet.tmp", "parts/chunk-00003.parquet", "runs.parquet", "summary.json",
             "sweep.json", "domain.png", ".vservo-sim.lock"],
)
def test_a_link_planted_where_a_file_of_the_sweep_goes_is_refused_and_its_target_untouched(folder, name, capsys):
    """A symbolic link at a part's (or its temporary file's) name, an output's or the lock's: refused, naming it;
    the file it points to keeps its bytes."""
    victim = folder.parent / "victim.txt"
    victim.write_bytes(b"precious\n")
    (folder / name).unlink(missing_ok=True)
    (folder / name).symlink_to(victim)
    rc, err = _resume(folder, capsys)
    _refused(rc, err, Path(name).name)
    assert victim.read_bytes() == b"precious\n"


def test_a_fresh_sweep_refuses_a_link_where_an_output_goes_before_running(tmp_path, capsys):
    """A link planted at summary.json in an empty --out: refused up front; nothing written through it."""
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"precious\n")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "summary.json").symlink_to(victim)
    rc, err = _cli([*ARGS, "--out", str(tmp_path / "out")], capsys)
    _refused(rc, err, "summary.json", "link")
    assert victim.read_bytes() == b"precious\n" and not (tmp_path / "out" / "parts").exists()


def test_a_parts_folder_that_is_a_link_is_refused(folder, tmp_path, capsys):
    """``parts`` replaced by a link to another folder: refused; nothing is written there."""
    elsewhere = tmp_path / "elsewhere"
    shutil.move(folder / "parts", elsewhere)
    (folder / "parts").symlink_to(elsewhere, target_is_directory=True)
    before = sorted(p.name for p in elsewhere.iterdir())
    rc, err = _resume(folder, capsys)
    _refused(rc, err, "parts")
    assert sorted(p.name for p in elsewhere.iterdir()) == before


def test_a_part_copied_under_another_chunks_name_is_refused_naming_it(folder, capsys):
    """chunk 0's part copied as chunk 3's: its metadata says chunk 0, runs 0-1: refused."""
    shutil.copy(folder / "parts" / "chunk-00000.parquet", folder / "parts" / "chunk-00003.parquet")
    rc, err = _resume(folder, capsys)
    _refused(rc, err, "chunk-00003.parquet", "chunk 0")


def test_a_part_of_another_sweep_is_refused(folder, tmp_path, capsys):
    """A part of a sweep with other settings (same chunking, other rolls) put in place of one: refused."""
    other = tmp_path / "other"
    sweep("rigid", grid=["roll_deg=0:150:5", GRID[1]], out=other, chunk=2)
    shutil.copy(other / "parts" / "chunk-00002.parquet", folder / "parts" / "chunk-00002.parquet")
    rc, err = _resume(folder, capsys)
    _refused(rc, err, "chunk-00002.parquet", "another sweep")


def test_a_truncated_or_empty_part_is_refused_naming_it(folder, capsys):
    """Half a part, then an empty one: each refused in one line naming the file."""
    part = folder / "parts" / "chunk-00001.parquet"
    data = part.read_bytes()
    for cut in (data[: len(data) // 2], b""):
        part.write_bytes(cut)
        rc, err = _resume(folder, capsys)
        _refused(rc, err, "chunk-00001.parquet")


def test_a_bit_flipped_part_is_refused_or_changes_nothing(finished, folder, capsys):
    """One bit flipped at spread offsets of a part: refused naming it, or (a byte of statistics or headers that
    the rows do not depend on) the same table; never a changed table."""
    part = folder / "parts" / "chunk-00002.parquet"
    data = part.read_bytes()
    want = pq.read_table(finished / "runs.parquet")
    refused = 0
    for k in range(1, 16):
        at = k * len(data) // 16
        part.write_bytes(data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1 :])
        rc, err = _resume(folder, capsys)
        if rc == 2:
            _refused(rc, err, "chunk-00002.parquet")
            refused += 1
        else:
            assert rc == 0 and pq.read_table(folder / "runs.parquet").equals(want), (at, err)
    assert refused >= 3  # the flips in the rows' bytes


def test_no_bit_flip_of_a_part_gives_other_rows(finished, tmp_path):
    """One bit flipped at every 7th byte of a part: read_part refuses it or reads the very rows it held (a flip
    in a literal of the compressed rows decodes without an error: the digest catches it)."""
    src = finished / "parts" / "chunk-00002.parquet"
    data = src.read_bytes()
    want = sweep_output.read_part(src, _sweep_id(finished), 2, range(4, 6))
    part, refused = tmp_path / "chunk-00002.parquet", 0
    for at in range(0, len(data), 7):
        part.write_bytes(data[:at] + bytes([data[at] ^ 0x04]) + data[at + 1 :])
        try:
            got = sweep_output.read_part(part, _sweep_id(finished), 2, range(4, 6))
        except SweepError:
            refused += 1
        else:
            assert got.equals(want), at
    assert refused > len(data) // 14


def test_a_part_whose_rows_were_rewritten_under_its_own_metadata_is_refused(folder, capsys):
    """A run's status changed from lost to converged, the part's metadata kept: the digest refuses it."""
    part = folder / "parts" / "chunk-00004.parquet"
    table = pq.read_table(part)
    status = ["converged" for _ in table["status"].to_pylist()]
    assert status != table["status"].to_pylist()  # the 160-degree runs are not all converged
    forged = table.set_column(table.schema.get_field_index("status"), "status", pa.array(status))
    pq.write_table(forged.replace_schema_metadata(table.schema.metadata), part)
    rc, err = _resume(folder, capsys)
    _refused(rc, err, "chunk-00004.parquet", "altered")


@pytest.mark.parametrize("name", ["chunk-abc.parquet", "notes.txt", "chunk-99999.parquet", "chunk-1.parquet"])
def test_a_stray_file_in_parts_is_refused_naming_it(folder, name, capsys):
    """Only parts/chunk-NNNNN.parquet of this sweep's chunks may be there."""
    shutil.copy(folder / "parts" / "chunk-00000.parquet", folder / "parts" / name)
    rc, err = _resume(folder, capsys)
    _refused(rc, err, name)


def test_a_stale_temporary_part_of_ours_is_removed_by_resume(folder, capsys):
    """A temporary part left by a killed sweep (a plain file) is cleared; the missing chunk is run again."""
    (folder / "parts" / "chunk-00003.parquet").unlink()
    stale = folder / "parts" / ".chunk-00003.parquet.k2j4.tmp"
    stale.write_bytes(b"PAR1 cut")
    rc, err = _resume(folder, capsys)
    assert rc == 0, err
    assert not stale.exists() and (folder / "parts" / "chunk-00003.parquet").is_file()


@pytest.mark.parametrize("text", [b"", b"{", b"\xff\xfe\x00", b"[]", b'"a"', b"[" * 100_000, b" " * (2 << 20)])
def test_a_damaged_settings_file_is_refused_naming_it(folder, text, capsys):
    """sweep.json empty, cut, not UTF-8, not an object, nested too deep, too large: one line naming sweep.json."""
    (folder / "sweep.json").write_bytes(text)
    rc, err = _resume(folder, capsys)
    _refused(rc, err, "sweep.json")


def test_the_final_table_check_refuses_a_doubled_run(folder, monkeypatch):
    """Even with the per-part checks bypassed, a table that holds a run twice is never written."""
    monkeypatch.setattr(sweep_output, "read_part", lambda path, *a: pq.read_table(path).replace_schema_metadata(None))
    shutil.copy(folder / "parts" / "chunk-00000.parquet", folder / "parts" / "chunk-00003.parquet")
    before = (folder / "runs.parquet").read_bytes()
    with pytest.raises(SweepError, match="exactly once"):
        sweep("rigid", grid=GRID, out=folder, chunk=2, resume=True)
    assert (folder / "runs.parquet").read_bytes() == before


def test_a_second_sweep_into_a_folder_in_use_is_refused_and_the_first_is_whole(tmp_path, capsys):
    """While a sweep runs (its first progress call), another into the same --out exits 2 naming the folder's
    user; the first sweep's table is whole."""
    seen: list[tuple[int, str]] = []

    def second(done, fail, total):
        if not seen:
            seen.append(_cli([*ARGS, "--out", str(tmp_path)], capsys))

    summary = sweep("rigid", grid=GRID, out=tmp_path, chunk=2, progress=second)
    (rc, err), = seen
    _refused(rc, err, "in use")
    assert summary["runs"] == 10 and pq.read_table(tmp_path / "runs.parquet")["run"].to_pylist() == list(range(10))


def test_a_second_sweep_into_a_finished_folder_is_refused(finished, folder, capsys):
    """A finished sweep's folder is not overwritten by a new sweep without --resume."""
    rc, err = _cli([*ARGS, "--out", str(folder)], capsys)
    _refused(rc, err, "already holds a sweep")
    assert pq.read_table(folder / "runs.parquet").equals(pq.read_table(finished / "runs.parquet"))


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--max-iter", "-5"], ["--max-iter", "max_iterations"]),
        (["--max-iter", "0"], ["--max-iter", "max_iterations"]),
        (["--grid", "noise_px=-1,0"], ["noise_px", "perturbations.noise_px"]),
        (["--samples", "lambda=-1:1", "--count", "3"], ["lambda", "task.lambda"]),
        (["--grid", "interaction=inverse"], ["interaction", "task.interaction"]),
        (["--set", "task.lambda=-3"], ["task.lambda"]),
        (["--grid", "seed=-1,2"], ["seed"]),
    ],
)
def test_what_run_refuses_the_sweep_refuses_and_creates_nothing(tmp_path, extra, names, capsys):
    """Overrides, --max-iter and each value of a swept scenario key go through the scenario's loader."""
    argv = ["sweep", "rigid", "--grid", "roll_deg=0:10:2", *extra, "--workers", "1", "--quiet"]
    if "--grid" in extra:  # the roll is not needed where the extra is a grid itself
        argv[2:4] = []
    rc, err = _cli([*argv, "--out", str(tmp_path / "out")], capsys)
    _refused(rc, err, *names)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--grid", "roll_deg=10:-10:3"], ["roll_deg", "a <= b"]),
        (["--samples", "roll_deg=10:-10"], ["roll_deg", "a <= b"]),
        (["--grid", "roll_deg=nan,1"], ["roll_deg", "finite"]),
        (["--grid", "roll_deg=0:inf:3"], ["roll_deg", "finite"]),
        (["--samples", "lambda=0.1:-inf"], ["lambda", "finite"]),
        (["--samples", "roll_deg=0:1", "--sample-seed", "-1"], ["--sample-seed"]),
        (["--samples", "roll_deg=0:1", "--sample-seed", str(2**70)], ["--sample-seed"]),
        (["--grid", "roll_deg=0:1:1e10"], ["roll_deg", "at most"]),
        (["--samples", "roll_deg=0:1", "--count", "2000000000"], ["--count"]),
        (["--grid", "roll_deg=0:1:3000", "--grid", "tx=0:1:3000"], ["9,000,000 runs", "GiB"]),
        (["--grid", "distance=0,1"], ["distance", "> 0"]),
        (["--grid", "azimuth_deg=-1e308:0:2"], ["azimuth_deg", "[-360, 360]"]),
        (["--samples", "tx=0:1e6"], ["tx", "[-100, 100]"]),
        (["--grid", "roll_deg=1,2", "--workers", "0"], ["--workers"]),
        (["--grid", "roll_deg=1,2", "--chunk", "0"], ["--chunk"]),
        (["--grid", "roll_deg=1,2", "--grid", "roll_deg=3"], ["twice"]),
    ],
)
def test_bad_sweep_arguments_are_one_line_exit_2_and_create_nothing(tmp_path, extra, names, capsys):
    """Reversed ranges, non-finite numbers, seeds outside numpy's, sizes that cannot fit, bad counts."""
    rc, err = _cli(["sweep", "rigid", *extra, "--quiet", "--out", str(tmp_path / "out")], capsys)
    _refused(rc, err, *names)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("grid, samples, count", [(["roll_deg=0:1:1e10"], [], 1), ([], ["tx=0:1"], 2 * MAX_RUNS),
                                                  (["roll_deg=0:1:5000", "tx=0:1:5000"], [], 1)])
def test_a_size_that_cannot_fit_is_refused_before_anything_is_allocated(grid, samples, count):
    """The number of runs is computed from the entries: refused with under 1 MB allocated."""
    tracemalloc.start()
    try:
        with pytest.raises(SweepError, match="at most"):
            parse_spec(grid, samples, count)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000


def test_the_settings_of_a_sweep_are_written_new_each_part_names_its_sweep(finished):
    """Each part's metadata holds this sweep's hash (of sweep.json's settings), its chunk and its runs."""
    settings = json.loads((finished / "sweep.json").read_text())
    meta = json.loads(pq.read_schema(finished / "parts" / "chunk-00004.parquet").metadata[b"vservo_sim.sweep"])
    assert meta["sweep"] == sweep_output.settings_hash(settings)
    assert (meta["chunk"], meta["runs"]) == (4, [8, 10])


def test_a_sweep_the_batch_cannot_run_is_refused_before_its_folder_is_made(tmp_path, capsys):
    """A scenario option the batch refuses (here a frame of latency) is one line and exit 2, with nothing printed
    on stdout and no --out folder left behind (no lock, no sweep.json)."""
    from vservo_sim.app import cli

    out = tmp_path / "sw"
    code = cli.main(["sweep", "rigid", "--grid", "azimuth_deg=-10:10:3", "--set", "perturbations.latency_frames=1",
                     "--set", 'camera={"width": 640, "height": 480, "fovy_deg": 45}', "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and "latency_frames" in captured.err and len(captured.err.strip().splitlines()) == 1
    assert captured.out == "" and not out.exists()
