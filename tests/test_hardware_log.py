"""The validate log: written as it streams, read back strictly; the run directory's one-run rule."""

import json

import numpy as np
import pytest

from pamjax import InputError
from pamjax._errors import RunFailed
from pamjax._output import RunDir
from pamjax.cli import main
from pamjax.hardware._log import CSV_COLUMNS, RUN_FILES, LogWriter, claim_log
from pamjax.identification._runs import read_csv, runs_from_log


def _row(step, index, angle=0.1, repeat=0):
    return (step, 0.877, repeat, index, index * 0.035, index * 35000, angle, 0.0, 10.0, 700, 0, 0.0)


def _log(path, rows):
    log = LogWriter(path)
    for r in rows:
        log.write(r)
    log.close()
    return log


def test_written_rows_read_back_as_runs(tmp_path):
    rows = [_row(s, i, angle=0.01 * i + s) for s in (0, 1) for i in range(4)]
    log = _log(tmp_path / "rig.csv", rows)
    assert log.rows == 8
    columns = read_csv(tmp_path / "rig.csv")
    assert tuple(columns) == CSV_COLUMNS
    runs = runs_from_log(columns)
    np.testing.assert_allclose(runs.angle, [[0, 0.01, 0.02, 0.03], [1, 1.01, 1.02, 1.03]])
    assert runs.mask.sum() == 8


def test_the_writer_never_overwrites(tmp_path):
    (tmp_path / "rig.csv").write_text("an earlier run")
    with pytest.raises(FileExistsError):
        LogWriter(tmp_path / "rig.csv")
    assert (tmp_path / "rig.csv").read_text() == "an earlier run"


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("0,0.877,0,0,0,0,nan,0,10,700,0,0\n", "line 2: angle_rad is not finite"),
        ("0,0.877,0,0,0,0,0.1,inf,10,700,0,0\n", "line 2: velocity_rad_s is not finite"),
        ("0,0.877,0,0,0,0,zero,0,10,700,0,0\n", "line 2: angle_rad = 'zero' is not a number"),
        ("0,0.877,0,0,0,0,0.1\n", "line 2: 7 fields, expected 12: the log is truncated"),
    ],
)
def test_a_bad_row_is_refused_naming_its_line(tmp_path, body, needle):
    path = tmp_path / "rig.csv"
    path.write_text(",".join(CSV_COLUMNS) + "\n" + body)
    with pytest.raises(InputError, match=needle):
        read_csv(path)


def test_not_a_log(tmp_path):
    path = tmp_path / "rig.csv"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="not a text CSV"):
        read_csv(path)
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(InputError, match="not a pamjax validate log"):
        read_csv(path)


def test_later_columns_are_read_too(tmp_path):
    path = tmp_path / "rig.csv"
    path.write_text(",".join((*CSV_COLUMNS, "extra")) + "\n" + ",".join(["1"] * 13) + "\n")
    assert read_csv(path)["extra"].tolist() == [1.0]


def test_a_run_with_lost_samples_is_not_replayed(tmp_path):
    _log(tmp_path / "rig.csv", [_row(0, i) for i in (0, 1, 2, 4, 5)])
    with pytest.raises(InputError, match=r"run \(step 0, repeat 0\) of the log misses samples"):
        runs_from_log(read_csv(tmp_path / "rig.csv"))


def test_identify_on_a_log_with_a_nan_row_is_bad_input(tmp_path, capsys):
    path = tmp_path / "rig.csv"
    rows = [",".join(map(str, _row(0, i))) for i in range(5)]
    rows[3] = rows[3].replace(",0.1,", ",nan,")
    path.write_text(",".join(CSV_COLUMNS) + "\n" + "\n".join(rows) + "\n")
    (tmp_path / "validate.json").write_text(json.dumps({"k": 300.0}))
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "line 5: angle_rad is not finite" in err


def _visible(path):
    return sorted(p.name for p in path.iterdir() if not p.name.startswith("."))


def test_a_run_directory_holds_one_run(tmp_path):
    """One run at a time (the directory's lock), and the old run deleted only once the new one
    has started (its first sample): a CONFIG the rig rejects leaves it as it was."""
    out = RunDir(str(tmp_path), RUN_FILES, overwrite=False).check()
    log = claim_log(out)
    for overwrite in (False, True):
        with pytest.raises(InputError, match="another pamjax run is writing there"):
            RunDir(str(tmp_path), RUN_FILES, overwrite=overwrite).check()
    log.write(_row(0, 0))  # started: the log is rig.csv from now on
    log.close()
    out.release()
    with pytest.raises(InputError, match="already holds a run"):
        RunDir(str(tmp_path), RUN_FILES, overwrite=False).check()
    for name in RUN_FILES:
        (tmp_path / name).write_text("old")
    rejected = RunDir(str(tmp_path), RUN_FILES, overwrite=True).check()
    log = claim_log(rejected)  # ... and the rig refuses the CONFIG: no sample
    log.close()
    log.path.unlink()
    rejected.release()
    assert all((tmp_path / name).read_text() == "old" for name in RUN_FILES)
    again = RunDir(str(tmp_path), RUN_FILES, overwrite=True).check()
    log = claim_log(again)
    assert all((tmp_path / name).read_text() == "old" for name in RUN_FILES)
    log.write(_row(0, 0))
    log.close()
    again.release()
    assert _visible(tmp_path) == ["rig.csv"]
    assert (tmp_path / "rig.csv").read_text().startswith("step,")


def test_a_full_disk_ends_the_run_instead_of_a_traceback(tmp_path):

    log = LogWriter(tmp_path / "rig.csv")
    log.close()
    log._fh = open("/dev/full", "w", newline="")  # every flush fails with ENOSPC
    with pytest.raises(RunFailed, match="No space left on device"):
        log.write(_row(0, 0))
    log.close()
