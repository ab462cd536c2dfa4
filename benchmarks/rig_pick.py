"""`python -m benchmarks.rig_pick`: does the spring pamjax picks hold on the rig?

For each rig (emulator options: the non-idealities, the true muscle with `--set`, the seed) it

1. runs the README's "Your own muscle" block, command by command, against an emulator with those
   options (record at two targets with K = 300 N/m, identify, `optimize --springs`, validate the
   pick), in `OUT/<rig>/workflow/`;
2. installs each spring of the catalogue in turn (a fresh emulator per spring: swapping a spring
   leaves the joint on its stop, the scenario's start) and measures the rig's total error of eq 21
   at the held-out target xd = 0.877 rad with `python -m pamjax.validate --config mine.toml`,
   which also gives the simulation from the run's start; in `OUT/<rig>/k<K>/`;
3. reports per spring the rig's total, validate's simulation, `optimize --springs`'s prediction
   and band, the pick and the rig's best, and the two criteria: the pick's rig total within
   max(0.5 rad, 5 %) of the best catalogue spring's, and the median over the catalogue of
   |rig - simulation| at most 1.0 rad. `OUT/report.json` and `OUT/report.md`.

The workflow runs at real time (its recording is in host mode: the host's controller answers each
35 ms sample, which a faster clock would make late). `--time-scale X` runs the sweep's emulators
X times faster than real time: faithful in rig mode (the emulator's clock counts 35 ms periods
whatever the wall time; the SMC runs on the rig) as long as the host keeps up; the watchdog gets
10 s of wall time (`--watchdog-periods` scaled) so that a loaded host does not trip it. The
README's own commands are run as printed, with the emulator's port for /dev/ttyUSB0 and the pick's
K for the spring of the validate-the-pick line.

    python -m benchmarks.rig_pick --rig paper-rig sticky --time-scale 10 --out /tmp/rig_pick
    python -m benchmarks.rig_pick --emulator "--rig paper-rig --friction 5 --seed 9" --out DIR

This is an evaluation, not a timed benchmark: nothing here is part of `make bench`.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import re
import shlex
import signal
import statistics
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
CATALOGUE = (60.0, 100.0, 150.0, 200.0, 300.0, 450.0, 600.0, 1000.0, 2000.0)
HELD_OUT_XD = 0.877
#: Rigs by name: emulator options. Others are given with --emulator.
RIGS = {
    "paper-rig": "--rig paper-rig",
    # The paper-rig's effects and quantisation without the sensor's random noise: repeatable.
    "paper-rig-quiet": "--rig paper-rig --noise-angle 0 --noise-velocity 0",
    "sticky": "--rig paper-rig --friction 25 --dead-zone 3 --dead-time 0.02 --seed 7",
    "other-muscle": "--rig paper-rig --set F0=5 --set F1=180 --set K1=3 --set B1=7 "
    "--friction 8 --lag 0.01 --seed 3",
}
#: Wall seconds the emulator's watchdog waits for the host.
WATCHDOG_WALL_S = 10.0


def readme_commands() -> list[list[str]]:
    """The command lines of the README's "Your own muscle" block, comments dropped."""
    text = README.read_text()
    section = text[text.index("## Your own muscle") :]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return [shlex.split(line) for line in block.splitlines() if line and not line.startswith("#")]


@contextlib.contextmanager
def emulator(options: list[str]):
    """An emulator process with `options`; yields its port."""
    cmd = [sys.executable, "-m", "pamjax.hardware.emulator", *options]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        if not line.startswith("PORT "):
            raise RuntimeError(f"the emulator did not start: {' '.join(cmd)}")
        yield line.split()[1]
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        proc.stdout.close()


def rig_options(spec: str, time_scale: float) -> list[str]:
    watchdog = math.ceil(WATCHDOG_WALL_S * time_scale / 0.035)
    return [
        *shlex.split(spec),
        "--time-scale",
        str(time_scale),
        "--watchdog-periods",
        str(watchdog),
    ]


def run_line(argv: list[str]) -> dict:
    """One command line, in this process: its `--json` object (validate: its validate.json)."""
    from pamjax import validate
    from pamjax.cli import main

    is_validate = argv[:3] == ["python", "-m", "pamjax.validate"]
    if not is_validate and argv[0] != "pamjax":
        raise RuntimeError(f"not a pamjax command: {shlex.join(argv)}")
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = validate.main(argv[3:]) if is_validate else main(argv[1:])
    if code != 0:
        raise RuntimeError(f"exit {code}: {shlex.join(argv)}")
    if is_validate:
        return json.loads((Path(argv[argv.index("--out") + 1]) / "validate.json").read_text())
    return json.loads(buffer.getvalue())


def workflow(port: str, commands: list[list[str]]) -> list[dict]:
    """The README block in the current directory: each line's result, in order. A validate line
    after the `optimize --springs` line installs the pick."""
    results, pick = [], None
    for argv in commands:
        argv = [port if a == "/dev/ttyUSB0" else a for a in argv]
        if pick is not None and "--spring-k" in argv:
            argv[argv.index("--spring-k") + 1] = f"{pick:g}"
            pick = None
        result = run_line(argv)
        if "pick" in result:
            pick = result["pick"]["k"]
        results.append(result)
    return results


def _total(report: dict) -> tuple[float, float]:
    (row,) = report["summary"]
    return row["rig"]["total_error_rad"]["mean"], row["simulation"]["total_error_rad"]


def evaluate(
    name: str,
    spec: str,
    out: Path,
    time_scale: float,
    catalogue=CATALOGUE,
    around: int | None = None,
) -> dict:
    """Steps 1-3 of the module docstring for one rig; its entry of report.json. With `around`,
    only the pick and `around` catalogue springs on each side of it are measured (a small case)."""
    base = out / name
    (base / "workflow").mkdir(parents=True, exist_ok=True)
    options = rig_options(spec, time_scale)
    with contextlib.chdir(base / "workflow"), emulator(rig_options(spec, 1.0)) as port:
        results = workflow(port, readme_commands())
    picked = next(r for r in results if "pick" in r)
    predicted = {s["k"]: s for s in picked["springs"]}
    config = base / "workflow" / "mine.toml"
    if around is not None:
        i = catalogue.index(picked["pick"]["k"])
        catalogue = catalogue[max(i - around, 0) : i + around + 1]
    rows = []
    for k in catalogue:
        argv = ["--spring-k", f"{k:g}", "--xd", str(HELD_OUT_XD), "--config", str(config)]
        argv += ["--out", str(base / f"k{k:g}"), "--overwrite"]
        with emulator(options) as port:
            rig, sim = _total(run_line(["python", "-m", "pamjax.validate", "--port", port, *argv]))
        p = predicted.get(float(k))
        rows.append({"k": float(k), "rig_total_rad": rig, "simulation_total_rad": sim,
                     "predicted_total_rad": p and p["predicted_total_rad"],
                     "band_rad": p and p["band_rad"]})  # fmt: skip
        print(f"{name}: K = {k:g}: rig {rig:.3f}, simulation {sim:.3f} rad", file=sys.stderr)
    return judge(name, spec, time_scale, rows, picked["pick"]["k"])


def judge(name: str, spec: str, time_scale: float, rows: list[dict], pick: float) -> dict:
    """The criteria on one rig's rows: pick near the rig's best, simulation near the rig."""
    best = min(rows, key=lambda r: r["rig_total_rad"])
    mine = next((r for r in rows if r["k"] == pick), None)
    median_gap = statistics.median(
        abs(r["rig_total_rad"] - r["simulation_total_rad"]) for r in rows
    )
    tolerance = max(0.5, 0.05 * best["rig_total_rad"])
    pick_rig = None if mine is None else mine["rig_total_rad"]
    return {
        "rig": name,
        "emulator": spec,
        "time_scale": time_scale,
        "springs": rows,
        "pick": pick,
        "pick_rig_total_rad": pick_rig,
        "best": best["k"],
        "best_rig_total_rad": best["rig_total_rad"],
        "pick_holds": pick_rig is not None and pick_rig <= best["rig_total_rad"] + tolerance,
        "median_abs_rig_minus_simulation_rad": median_gap,
        "simulation_holds": median_gap <= 1.0,
    }


def markdown(entries: list[dict]) -> str:
    lines = []
    for e in entries:
        lines += [
            f"## {e['rig']}: `{e['emulator']}`, time scale {e['time_scale']:g}",
            "",
            "| K (N/m) | rig | validate sim | predicted | band |",
            "|---|---|---|---|---|",
        ]
        for r in e["springs"]:
            band = r["band_rad"] or [None, None]
            cells = [r["rig_total_rad"], r["simulation_total_rad"], r["predicted_total_rad"]]
            text = " | ".join("-" if c is None else f"{c:.3f}" for c in cells)
            bands = ", ".join("inf" if b is None else f"{b:.3f}" for b in band)
            mark = " (pick)" if r["k"] == e["pick"] else ""
            mark += " (rig's best)" if r["k"] == e["best"] else ""
            lines.append(f"| {r['k']:g}{mark} | {text} | [{bands}] |")
        lines += [
            "",
            f"pick {e['pick']:g} N/m (rig {_num(e['pick_rig_total_rad'])} rad), rig's best "
            f"{e['best']:g} N/m ({e['best_rig_total_rad']:.3f} rad): "
            f"{'holds' if e['pick_holds'] else 'FAILS'}; median |rig - sim| "
            f"{e['median_abs_rig_minus_simulation_rad']:.3f} rad: "
            f"{'holds' if e['simulation_holds'] else 'FAILS'}",
            "",
        ]
    return "\n".join(lines)


def _num(x) -> str:
    return "-" if x is None else f"{x:.3f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.rig_pick", description=__doc__)
    p.add_argument("--rig", nargs="+", choices=sorted(RIGS), default=[], help="named rigs")
    p.add_argument("--emulator", action="append", default=[], help="emulator options of a rig")
    p.add_argument("--time-scale", type=float, default=1.0)
    p.add_argument("--catalogue", type=float, nargs="+", default=CATALOGUE)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    rigs = [(n, RIGS[n]) for n in args.rig]
    rigs += [(f"rig{i + 1}", spec) for i, spec in enumerate(args.emulator)]
    if not rigs:
        p.error("give --rig NAME ... or --emulator OPTIONS")
    args.out.mkdir(parents=True, exist_ok=True)
    entries = []
    for name, spec in rigs:
        out = args.out.resolve()
        entries.append(evaluate(name, spec, out, args.time_scale, tuple(args.catalogue)))
        (args.out / "report.json").write_text(json.dumps(entries, indent=2) + "\n")
        (args.out / "report.md").write_text(markdown(entries))
    print(markdown(entries))
    return 0 if all(e["pick_holds"] and e["simulation_holds"] for e in entries) else 1


if __name__ == "__main__":
    sys.exit(main())
