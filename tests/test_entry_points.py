"""One validation path for every entry point: `pamjax`, `python -m pamjax.validate`, the emulator,
the QEMU launcher and the rig fit read `--preset/--config/--set` through `cli._common`, so a bad
value gets the same one-line answer (exit 2, `PROG: error: MESSAGE`) from each of them, before any
of them touches a port, a pty or QEMU."""

import pytest

from pamjax import validate
from pamjax.cli import _fit_rig
from pamjax.cli import main as pamjax_main
from pamjax.hardware import qemu
from pamjax.hardware.emulator import __main__ as emulator


def _entry_points(tmp_path):
    """(name, prog as it signs its messages, run(argv) -> exit code)."""
    rig = ["--port", str(tmp_path / "no-such-port"), "--spring-k", "300"]
    return [
        ("pamjax", "pamjax", lambda argv: pamjax_main(["params", *argv])),
        ("validate", "validate", lambda argv: validate.main([*rig, "--out", "out", *argv])),
        ("emulator", "emulator", emulator.main),
        ("qemu", "qemu", qemu.main),
        ("fit_rig", "fit_rig", _fit_rig.main),
    ]


BAD_TOML = "F1 = [1, 2\n"
UNPHYSICAL_TOML = "B1 = -4.0\n"

BAD = [
    ("--set Q9=1", "unknown scenario field: Q9"),
    ("--set F1", "--set expects NAME=VALUE"),
    ("--set =3", "--set expects NAME=VALUE"),
    ("--set F1=abc", "F1 must be a number"),
    ("--set F1=-1", "F1 must be > 0"),
    ("--set B0=-0.5", "B0 must be >= 0"),
    ("--set B3=1e-12", "B3 must be <= 0"),
    ("--set horizon=nan", "horizon must be finite"),
    ("--set m=inf", "m must be finite"),
    ("--set r=0", "r must be > 0"),
    ("--set T=0", "T must be > 0"),
    ("--set damping=wet", "damping must be one of"),
    ("--set C1=2 --set u_max=-1e300", "u_max must be > 0"),
    ("--preset nope", "nope"),
    ("--config {tmp}/missing.toml", "config file not found"),
    ("--config {tmp}/bad.toml", "cannot read config file"),
    ("--config {tmp}/unphysical.toml", "B1 must be >= 0"),
]


@pytest.mark.parametrize("argv, words", BAD)
def test_a_bad_scenario_gets_the_same_answer_everywhere(tmp_path, monkeypatch, capsys, argv, words):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text(BAD_TOML)
    (tmp_path / "unphysical.toml").write_text(UNPHYSICAL_TOML)
    argv = argv.format(tmp=tmp_path).split(" ")
    answers = {}
    for name, prog, run in _entry_points(tmp_path):
        code = run(argv)
        out, err = capsys.readouterr()
        assert code == 2 and out == "" and err.count("\n") == 1, (name, out, err)
        head = f"{prog}: error: "
        assert err.startswith(head) and words in err, (name, err)
        answers[name] = err[len(head) :]
    assert len(set(answers.values())) == 1, answers
    assert not (tmp_path / "out").exists()  # validate refused before it made --out


def test_an_effective_value_is_said_the_same_way(tmp_path, capsys):
    """Outside the nominal range but physical: one warning line, the same from pamjax and
    validate (which then stops on its missing port)."""
    lines = []
    for _, _, run in _entry_points(tmp_path)[:2]:
        run(["--set", "F0=-100", "--set", "K1=-0.5"])
        err = capsys.readouterr().err.splitlines()
        (warning,) = [line for line in err if "warning" in line]
        lines.append(warning)
    assert lines[0] == lines[1] and lines[0].startswith("pamjax: warning: effective values")
    assert "dead zone of 0.5 kPa" in lines[0] and "K1 = -0.5 < 0" in lines[0]


#: Bad seeds and why (a seed is read like every count: "1e3" is 1000, so it is a good one).
SEEDS = [
    ("-1", "must be >= 0"),
    ("4294967296", "must be at most 4294967295"),
    ("1.5", "not an integer"),
    ("0x10", "not an integer"),
    ("", "not an integer"),
    ("nan", "not an integer"),
    ("\u0661", "ASCII digits only"),
]


@pytest.mark.parametrize(("value", "why"), SEEDS)
def test_a_bad_seed_gets_the_same_answer_everywhere(capsys, value, why):
    """`--seed` is one argument type (a u32) in `pamjax`, the emulator and the QEMU launcher."""
    answers = []
    for run in (lambda a: pamjax_main(["sweep", *a]), emulator.main, qemu.main):
        assert run(["--seed", value]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        answers.append(err[err.index("argument --seed:") :])
    assert len(set(answers)) == 1 and why in answers[0] and "(a seed, 0 to 2^32 - 1)" in answers[0]


@pytest.mark.parametrize(
    "assignment", ["ctrl_delay=1", "model_omits=K1,B1", "e_dot=difference", "substeps=4"]
)
def test_the_rig_path_refuses_a_simulation_only_reading(tmp_path, monkeypatch, capsys, assignment):
    """The firmware, the emulator and the QEMU board run the paper's equations as written: a
    model reading (docs/readings.md) is refused with one line before a port or QEMU is touched,
    while `pamjax` takes it."""
    monkeypatch.chdir(tmp_path)
    for name, prog, run in _entry_points(tmp_path)[:4]:
        code = run(["--set", assignment])
        err = capsys.readouterr().err
        if name == "pamjax":
            assert code == 0, err
            continue
        assert code == 2 and err.count("\n") == 1, (name, err)
        assert err.startswith(f"{prog}: error: ") and "for simulation only" in err, (name, err)
        assert assignment.split("=")[0] in err
    assert not (tmp_path / "out").exists()
