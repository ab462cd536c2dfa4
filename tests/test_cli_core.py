"""`pamjax params | cost | simulate | calibrate`: JSON contracts and exit codes."""

import json
import subprocess
import sys

import pytest

import pamjax
from pamjax.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_params_json_has_every_symbol(capsys):
    code, out, _ = run(capsys, "params", "--json")
    data = json.loads(out)
    assert code == 0
    for name in "F0 F1 K0 K1 B0 B1 B2 B3 m r FL M L T xd alpha C1 C2 C3 horizon u_max".split():
        assert name in data
    assert data["horizon"] == pamjax.paper_scenario().horizon  # seconds, as the preset holds it


def test_params_toml_loads_back(capsys, tmp_path):
    code, out, _ = run(capsys, "params", "--toml", "--set", "C2=7")
    path = tmp_path / "p.toml"
    path.write_text(out)
    code, out, _ = run(capsys, "params", "--json", "--config", str(path))
    assert code == 0 and json.loads(out)["C2"] == 7.0


def test_cost_json(capsys):
    code, out, _ = run(capsys, "cost", "--k", "300", "200", "--json")
    rows = json.loads(out)["costs"]
    assert code == 0
    assert [r["k"] for r in rows] == [300.0, 200.0] and all(r["cost"] < 1e3 for r in rows)
    # K <= 0 has eq 21's penalty, not a cost: refused, never printed as one
    code, out, err = run(capsys, "cost", "--k", "300", "-5", "--json")
    assert code == 2 and out == "" and "must be > 0" in err


def test_cost_follows_set_and_preset(capsys):
    _, a, _ = run(capsys, "cost", "--k", "300", "--json")
    _, b, _ = run(capsys, "cost", "--k", "300", "--json", "--set", "B0=30")
    _, c, _ = run(capsys, "cost", "--k", "300", "--json", "--preset", "si")
    costs = {json.loads(x)["costs"][0]["cost"] for x in (a, b, c)}
    assert len(costs) == 3


def test_simulate_json_and_plot(capsys, tmp_path):
    png = tmp_path / "step.png"
    code, out, _ = run(capsys, "simulate", "--k", "300", "--json", "--plot", str(png))
    data = json.loads(out)
    assert code == 0
    assert set(data["metrics"]) == {
        "overshoot_rad",
        "delay_time_s",
        "rise_time_s",
        "settling_time_s",
        "steady_state_error_rad",
        "total_error_rad",
    }
    assert len(data["t"]) == len(data["angle"]) == len(data["pressure_kpa"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_grad_check_plot(capsys, tmp_path):
    png = tmp_path / "grad.png"
    code, out, _ = run(capsys, "grad-check", "--n", "7", "--json", "--plot", str(png))
    data = json.loads(out)
    assert code == 0 and data["plot"] == str(png) and len(data["points"]) == 7
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, named",
    [
        (["cost", "--k", "abc"], "abc"),
        (["cost", "--k", "nan"], "nan"),
        (["cost"], "--k"),
        (["simulate", "--k", "0"], "'0'"),
        (["simulate", "--k", "-3"], "-3"),
        (["cost", "--k", "1", "--set", "m=0"], "m must be > 0"),
        (["cost", "--k", "1", "--set", "r=-1"], "r must be > 0"),
        (["cost", "--k", "1", "--set", "T=0"], "T must be > 0"),
        (["cost", "--k", "1", "--set", "horizon=0.001"], "horizon"),
        (["cost", "--k", "1", "--set", "u_max=0"], "u_max must be > 0"),
        (["cost", "--k", "1", "--set", "B0=inf"], "B0 must be finite"),
        (["cost", "--k", "1", "--set", "B0=nan"], "B0 must be finite"),
        (["cost", "--k", "1", "--set", "Q=1"], "unknown scenario field: Q"),
        (["cost", "--k", "1", "--set", "C1"], "NAME=VALUE"),
        (["cost", "--k", "1", "--set", "C1=fast"], "C1 must be a number"),
        (["cost", "--k", "1", "--set", "damping=sticky"], "damping"),
        (["cost", "--k", "1", "--preset", "nope"], "nope"),
        (["cost", "--k", "1", "--config", "/nonexistent.toml"], "/nonexistent.toml"),
        (["frobnicate"], "frobnicate"),
        (["calibrate", "--samples", "0"], "0"),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, argv, named):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert named in err
    assert "Traceback" not in err


def test_bad_config_contents(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("m = -1.0\nwhat = 2\n")
    code, _, err = run(capsys, "cost", "--k", "1", "--config", str(cfg))
    assert code == 2 and "what" in err


def test_console_script_entry_point():
    out = subprocess.run(
        [sys.executable, "-m", "pamjax", "cost", "--k", "300", "--json"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout)["costs"][0]["k"] == 300.0


def test_a_reader_that_closes_stdout_early_gets_no_traceback():
    # `pamjax params --json | head -c 10`: the reader is gone before pamjax writes (it takes a
    # second to import JAX), so the write fails with EPIPE; that is exit 1, silently.
    proc = subprocess.Popen(
        [sys.executable, "-m", "pamjax", "params", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    proc.stdout.close()
    err = proc.stderr.read()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 1
    assert "Traceback" not in err and "Error" not in err, err
