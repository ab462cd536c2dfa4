"""Issue 10's CLI examples, one by one: each ended in a traceback, a C++ abort, a NaN printed with
exit 0 or a run of days; each is now exit 2 with one line naming the value and the limit, or a
finite result. Plus the one-report-per-directory rule, signals and undecodable argv bytes."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from pamjax.cli import main
from pamjax.report import RUN_FILES

#: A fresh interpreter, with nothing from this test process (other than the environment).
PYTHON = [sys.executable, "-m", "pamjax"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, *argv) -> str:
    """Run; assert exit 2 with exactly one line on stderr and nothing on stdout; the line."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (argv, out, err)
    assert out == "" and len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["simulate", "--set", "xd=0", "--k", "300"], ["xd = 0"]),
        (["cost", "--set", "T=5e-324", "--k", "300"], ["inf Euler steps per rollout", "1e+07"]),
        (["simulate", "--k", "1e300"], ["unstable", "up to about 3.1"]),
        (["cost", "--k", "1e10"], ["K = 1e+10 N/m: the rollout is unstable", "2.44e+04 N/m"]),
        (["cost", "--k", "300", "1e5"], ["K = 100000 N/m"]),
        (
            ["sweep", "--samples", "10", "--seed", "99999999999999999999999"],
            ["--seed", "4294967295"],
        ),
        (["optimize", "--seed", "99999999999999999999999"], ["--seed", "at most 4294967295"]),
        (["sensitivity", "--seed", "-1"], ["--seed", ">= 0"]),
        (["sweep", "--samples", "1e12"], ["3.19e+16 Euler steps", "limit is 1e+12", "MAX_STEPS"]),
        (["calibrate", "--samples", "1e12"], ["calibration asks for", "MAX_STEPS"]),
        (["grad-check", "--n", "1e12"], ["grad-check asks for 1e+15 Euler steps"]),
        (["cost", "--set", "horizon=1e12", "--k", "300"], ["2.86e+13 Euler steps per rollout"]),
        (["cost", "--set", "T=1e-9", "--k", "300"], ["5e+09 Euler steps per rollout"]),
        (["optimize", "--method", "adam", "--steps", "110210"], ["4.73e+07 Euler steps one after"]),
        (["grad-check", "--k", "1e300", "--json"], ["every point is unstable", "K = 1e+300"]),
        (["optimize", "--starts", "10", "1e300"], ["--starts: K = 1e+300 N/m", "unstable"]),
        (["sweep", "--samples", "10", "--dist", "m=uniform:150%"], ["can draw m = -7.5"]),
        (["sweep", "--samples", "10", "--dist", "m=normal:20%"], ["8.29 sigma", "m must be > 0"]),
        (["sweep", "--samples", "10", "--dist", "F0=normal:1e308"], ["F0 must be finite"]),
        (["sweep", "--samples", "20", "--k", "300", "--dist", "F0=normal:1e300"], ["every one"]),
        (["simulate", "--k", "300", "--plot", "/proc/x.png"], ["--plot", "cannot write"]),
        (["simulate", "--k", "300", "--plot", "x.foo"], ["--plot", "extension '.foo'"]),
        (["simulate", "--k", "300", "--plot", "x"], ["--plot", "no extension"]),
        (["calibrate", "--write", "/proc/x.toml"], ["--write", "cannot write"]),
        (["cost", "--k", "\u0661\u0662"], ["--k", "not a number"]),
        (["cost", "--k", "300", "--set", "C1=\uff11"], ["C1 must be a number"]),
        (["sweep", "--samples", "\uff11\uff10"], ["--samples", "ASCII"]),
    ],
)
def test_issue_examples_are_refused_with_one_line(capsys, argv, needles):
    err = refused(capsys, *argv)
    for needle in needles:
        assert needle in err, err


def test_the_grid_that_aborted_is_refused_before_any_allocation():
    """`optimize --method grid --grid-points 1e12` was a C++ abort (rc -6, no message): in a
    subprocess, so that a regression cannot take the test process with it."""
    argv = ["optimize", "--method", "grid", "--grid-points", "1000000000000"]
    proc = subprocess.run([*PYTHON, *argv], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        "pamjax: error: the grid search asks for 1.43e+14 Euler steps (1e+12 rollouts x 143"
        " steps); the limit is 1e+12 (PAMJAX_MAX_STEPS raises it)"
    ]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("horizon = 1e29\n", "2.86e+30 Euler steps per rollout"),
        ("T = 1" + "0" * 400 + "\n", "T must be finite, got an integer of 400 digits"),
        ("m = 1" + "0" * 5000 + "\n", "Exceeds the limit (4300 digits)"),
        ("[model]\nF0 = nan\nF1 = 1\nK0 = 1\nK1 = 1\nB0 = 1\nB1 = 1\nB2 = 1\nB3 = 1\n",
         "model.F0 must be finite, got nan"),
        ("[model]\nF0 = 1\nF1 = inf\nK0 = 1\nK1 = 1\nB0 = 1\nB1 = 1\nB2 = 1\nB3 = 1\n",
         "model.F1 must be finite, got inf"),
        ("xd = \u0661\n", "cannot read config file"),
    ],
)  # fmt: skip
def test_toml_values_are_validated_like_set(capsys, tmp_path, text, needle):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    assert needle in refused(capsys, "cost", "--k", "300", "--config", str(cfg))


def test_toml_that_is_not_utf8(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(b"m = 15\n# caf\xe9\n")
    err = refused(capsys, "cost", "--k", "300", "--config", str(cfg))
    assert "not UTF-8 text (byte 0xe9 at offset 12)" in err


def test_grad_check_flags_and_excludes_non_finite_points(capsys):
    code, out, _ = run(capsys, "grad-check", "--k", "300", "1e300", "--json")
    data = json.loads(out)
    assert code == 0
    good, bad = data["points"]
    assert bad["nonfinite"] and bad["kink"] and bad["rel_diff"] is None
    assert not good["nonfinite"] and good["rel_diff"] < 1e-6
    assert data["summary"]["n_nonfinite"] == 1
    assert data["summary"]["max_rel_diff_unflagged"] == good["rel_diff"]


def test_plot_into_a_directory_reports_the_file_written(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "--k", "300", "--plot", f"{tmp_path}/", "--json")
    assert code == 0
    written = tmp_path / "simulate.png"
    assert json.loads(out)["plot"] == str(written)
    assert written.read_bytes()[:4] == b"\x89PNG"
    code, out, _ = run(capsys, "simulate", "--k", "300", "--plot", str(tmp_path))
    assert f"plot written to {written}" in out
    blocker = tmp_path / "file"
    blocker.write_text("x")
    err = refused(capsys, "simulate", "--k", "300", "--plot", str(blocker / "sub" / "x.png"))
    assert "is not a directory" in err


def test_reproduce_keeps_one_report_per_directory(capsys, tmp_path, monkeypatch):
    """A used --out is refused before any work; --overwrite deletes the earlier report's files
    (and only those); a directory named like a report file is never deleted."""
    from pamjax.report import _reproduce as report

    monkeypatch.setattr(report, "_run_section", lambda *a: {"available": False, "reason": "t"})
    out = tmp_path / "r"
    assert run(capsys, "reproduce", "--out", str(out))[0] == 0
    (out / "landscape.png").write_text("an earlier run's figure")
    (out / "notes.txt").write_text("mine")
    err = refused(capsys, "reproduce", "--out", str(out))
    assert "already holds a run (REPORT.md, report.json, landscape.png)" in err
    assert "--overwrite" in err
    assert run(capsys, "reproduce", "--out", str(out), "--overwrite")[0] == 0
    files = sorted(p.name for p in out.iterdir() if p.name != ".pamjax-run.lock")  # the run lock
    assert files == ["REPORT.md", "notes.txt", "report.json"]
    (out / "grad_check.png").mkdir()
    err = refused(capsys, "reproduce", "--out", str(out), "--overwrite")
    assert "grad_check.png there is a directory" in err
    assert set(RUN_FILES) >= {"REPORT.md", "report.json", "fig5_step_responses.png"}


def test_reproduce_interrupted_keeps_a_report_saying_so(capsys, tmp_path, monkeypatch):
    from pamjax._signals import Interrupted
    from pamjax.report import _reproduce as report

    def section(name, *_args):
        if name == "grid":
            raise Interrupted("SIGTERM")
        return {"available": False, "reason": "t"}

    monkeypatch.setattr(report, "_run_section", section)
    out = tmp_path / "r"
    code, stdout, err = run(capsys, "reproduce", "--out", str(out))
    assert code == 1 and stdout == ""
    assert err.splitlines()[-1] == (
        f"pamjax: interrupted (SIGTERM; the partial report is in {out})"
    )
    data = json.loads((out / "report.json").read_text())
    assert data["interrupted"] == "SIGTERM"
    assert data["sections"]["grid"]["reason"] == "interrupted (SIGTERM) during this section"
    assert data["sections"]["units"]["reason"] == "not run: interrupted (SIGTERM)"
    assert "**Interrupted (SIGTERM):**" in (out / "REPORT.md").read_text()


def test_sigterm_mid_run_exits_1_with_one_line(tmp_path):
    """A real SIGTERM to `pamjax reproduce` while it works: exit 1, one line, the report kept."""
    out = tmp_path / "r"
    proc = subprocess.Popen(
        [*PYTHON, "reproduce", "--out", str(out), "--quick"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines = []
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:  # wait until it is inside the second section
        line = proc.stderr.readline()
        lines.append(line)
        if not line or line.startswith("reproduce [2/"):
            break
    proc.send_signal(signal.SIGTERM)
    rest = proc.stderr.read()
    assert proc.wait(timeout=300) == 1
    proc.stdout.close()
    proc.stderr.close()
    err = "".join(lines) + rest
    assert "Traceback" not in err, err
    assert err.splitlines()[-1].startswith("pamjax: interrupted (SIGTERM; the partial report")
    assert json.loads((out / "report.json").read_text())["interrupted"] == "SIGTERM"


def test_undecodable_argv_bytes(tmp_path):
    """Bytes that are not UTF-8 reach Python as lone surrogates; printing them must not raise
    (stdout is strict UTF-8): a file name is accepted and shown escaped, a number refused."""
    env = {**os.environ, "PYTHONIOENCODING": "utf-8"}
    plot = os.fsencode(tmp_path) + b"/\xff.png"
    argv = [os.fsencode(a) for a in PYTHON]
    proc = subprocess.run(
        [*argv, b"simulate", b"--k", b"300", b"--plot", plot], capture_output=True, env=env,
        timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert os.path.exists(plot)
    assert b"plot written to " in proc.stdout and b"\\udcff.png" in proc.stdout
    proc = subprocess.run([*argv, b"cost", b"--k", b"3\xff"], capture_output=True, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [b"pamjax: error: argument --k: not a number: '3\\udcff'"]
