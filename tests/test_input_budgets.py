"""Every input's kind, size and depth bounded before it is read (`pamjax._inputs`), every entry
point's work budgeted up front, and every file written whole or not at all (`write_whole`).
Generated cases: file kinds, sizes around the budget, nesting depths, cut points, failing
writers."""

import ast
import contextlib
import io
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pamjax import InputError, _limits
from pamjax._inputs import read_input
from pamjax._output import write_whole
from pamjax.cli import main
from pamjax.cli._common import MAX_LINE
from pamjax.hardware._log import CSV_COLUMNS
from pamjax.identification._runs import read_csv
from pamjax.model._config import load_toml

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
PACKAGE = Path(__file__).resolve().parents[1] / "pamjax"


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _refused(argv):
    code, out, err = _cli(argv)
    assert code == 2 and out == "" and "Traceback" not in err, (argv, code, err)
    line = err.splitlines()[-1]
    assert line.startswith("pamjax: error: ") and len(line) <= MAX_LINE + 60, line[:200]
    return line


@pytest.fixture(scope="module")
def specials(tmp_path_factory):
    """Paths that are not regular files: a FIFO with no writer, a directory, a device."""
    root = tmp_path_factory.mktemp("specials")
    os.mkfifo(root / "fifo")
    (root / "dir").mkdir()
    return {"fifo": root / "fifo", "dir": root / "dir", "device": Path("/dev/zero")}


@pytest.mark.parametrize("kind", ["fifo", "dir", "device"])
@pytest.mark.parametrize(
    "argv",
    [["params", "--config", "{}"], ["identify", "{}", "--k", "300"]],
)
def test_what_is_not_a_regular_file_is_refused_unread(specials, kind, argv):
    """/dev/zero would be read until the memory runs out, a FIFO with no writer blocks forever."""
    line = _refused([a.format(specials[kind]) for a in argv])
    assert "not a regular file" in line


@SETTINGS
@given(size=st.integers(0, 4000), limit=st.integers(1, 3000))
def test_size_is_bounded_before_reading(tmp_path_factory, monkeypatch, size, limit):
    path = tmp_path_factory.mktemp("size") / "x.toml"
    path.write_bytes(b"#" * size)
    with monkeypatch.context() as m:
        m.setenv("PAMJAX_MAX_CONFIG_BYTES", str(limit))
        if size > limit:
            with pytest.raises(InputError, match="PAMJAX_MAX_CONFIG_BYTES raises it"):
                read_input(path, "config file", "config")
        else:
            assert read_input(path, "config file", "config") == b"#" * size


@SETTINGS
@given(depth=st.integers(1, 6000), table=st.booleans())
def test_nesting_of_any_depth_is_one_line(tmp_path_factory, depth, table):
    path = tmp_path_factory.mktemp("deep") / "deep.toml"
    open_, close = ("{x = ", "}") if table else ("[", "]")
    path.write_text("xd = " + open_ * depth + close * depth + "\n")
    with pytest.raises(InputError) as info:
        load_toml(path)  # a list or table is never a number: refused whatever the depth
    assert "\n" not in str(info.value)


@SETTINGS
@given(n=st.integers(1001, 3_000_000))
def test_a_huge_value_is_cut_in_the_error_line(tmp_path_factory, n):
    path = tmp_path_factory.mktemp("long") / "long.toml"
    path.write_text(f'xd = "{"a" * min(n, 900_000)}"\n')
    line = _refused(["params", "--config", str(path)])
    assert "characters cut" in line


def _write_log(path, rows, bom=False):
    text = ",".join(CSV_COLUMNS) + "\r\n"
    for i in range(rows):
        text += f"0,0.877,0,{i},{i * 0.035:.3f},{i * 35000},0.{i + 1},0.0,10.5,700,0,0.0\r\n"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    return text


@SETTINGS
@given(rows=st.integers(1, 12), cut=st.integers(1, 60), bom=st.booleans())
def test_a_cut_last_row_is_detected(tmp_path_factory, rows, cut, bom):
    """A log read whole (a byte-order mark or not), or refused naming the cut row; never a cut
    row read as a sample."""
    path = tmp_path_factory.mktemp("cut") / "rig.csv"
    text = _write_log(path, rows, bom)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - cut])
    whole = len(data) - cut >= len(data) - len(text.encode()) + len(text.rstrip("\r\n").encode())
    try:
        columns = read_csv(path)
    except InputError as exc:
        assert "cut" in str(exc) or "fields" in str(exc) or "no samples" in str(exc)
        return
    n = len(columns["index"])
    assert whole or n < rows  # only whole rows are read
    assert np.array_equal(columns["index"], np.arange(n))


def test_a_bom_log_is_read(tmp_path):
    _write_log(tmp_path / "rig.csv", 4, bom=True)
    assert list(read_csv(tmp_path / "rig.csv")["index"]) == [0, 1, 2, 3]


@pytest.mark.parametrize(("runs", "refused"), [(400, False), (4000, True)])
def test_identify_budget_counts_the_runs(monkeypatch, runs, refused):
    """400 runs of 144 samples: about 4.8 GB (measured 4.7); 4000 runs: refused up front."""
    monkeypatch.setenv("PAMJAX_MAX_MEMORY", "16e9")
    work = _limits.identify_work(100, 6, runs * 144, 144, runs)
    assert work.bytes == 13 * (runs * 144) * (6 + 2 * runs) * 8
    if runs == 400:
        assert work.bytes == pytest.approx(4.83e9, rel=0.01)
    if refused:
        with pytest.raises(InputError, match=r"identify (asks for|needs about)"):
            _limits.check(work)
    else:
        _limits.check(work)


@pytest.mark.parametrize("value", ["1e300", "86401", "inf"])
def test_timeouts_are_bounded(tmp_path, value):
    from pamjax.cli._validate_command import main as validate

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        argv = ["--port", "x", "--spring-k", "300", "--out", str(tmp_path)]
        argv += ["--handshake-timeout", value]
        assert validate(argv) == 2
    assert "--handshake-timeout" in err.getvalue() and err.getvalue().count("\n") == 1


# -- every file written whole or not at all ---------------------------------------------------


@SETTINGS
@given(old=st.none() | st.binary(max_size=50), new=st.binary(max_size=200), fail=st.booleans())
def test_write_whole_leaves_the_old_file_or_the_whole_new_one(tmp_path_factory, old, new, fail):
    path = tmp_path_factory.mktemp("whole") / "figure.png"
    if old is not None:
        path.write_bytes(old)

    def writer(tmp):
        tmp.write_bytes(new[: len(new) // 2])
        if fail:
            raise OSError(28, "No space left on device")
        tmp.write_bytes(new)

    if fail:
        with pytest.raises(OSError):
            write_whole(path, writer)
        assert (path.read_bytes() if path.exists() else None) == old
    else:
        write_whole(path, writer)
        assert path.read_bytes() == new
    assert [p.name for p in path.parent.iterdir()] == (["figure.png"] if path.exists() else [])


def test_no_module_writes_a_result_file_in_place():
    """The rule, as code: a figure or a text file is written by `write_whole` (to its `tmp`),
    never to its final path, so a full disk cannot leave a 0-byte PNG behind."""
    offenders = []
    for file in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(file.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                name = node.func.attr
                if name == "savefig" and not (node.args and _is_tmp(node.args[0])):
                    offenders.append(f"{file.name}:{node.lineno} savefig")
                if name in ("write_text", "write_bytes") and not _is_tmp(node.func.value):
                    offenders.append(f"{file.name}:{node.lineno} {name}")
    # Not a result: the QEMU board's parameter block, in the launcher's own temporary directory.
    assert [o for o in offenders if not o.startswith("_qemu.py:")] == []


def _is_tmp(node) -> bool:
    return isinstance(node, ast.Name) and node.id == "tmp"


def test_a_full_disk_leaves_no_partial_png(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def full(self, path, **kw):
        Path(path).write_bytes(b"\x89PNG")  # what a full disk lets through
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full)
    code, _, err = _cli(["simulate", "--k", "300", "--set", "horizon=0.5", "--plot",
                           str(tmp_path / "s.png")])  # fmt: skip
    assert code == 1 and "No space left" in err and list(tmp_path.iterdir()) == []


ELF = PACKAGE.parent / "hardware" / "firmware" / "build" / "qemu" / "firmware.elf"


@pytest.mark.skipif(not ELF.exists(), reason="the QEMU firmware is not built")
@SETTINGS
@given(cut=st.integers(1, 10**6))
def test_a_truncated_firmware_image_is_refused(cut):
    """The QEMU launcher's check: an image cut anywhere misses its section table or a segment."""
    from pamjax.hardware._qemu import _whole_elf32

    image = ELF.read_bytes()
    assert _whole_elf32(image) and not _whole_elf32(image[: max(len(image) - cut, 0)])
