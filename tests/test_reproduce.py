"""`pamjax reproduce`: the report's files, its numbers against independent computations, the CLI."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import pamjax
import pamjax.report._sections
from pamjax import _paper_values as pv
from pamjax.cli import main as cli_main
from pamjax.report import SECTIONS, figures, load_report, reproduce
from pamjax.report._markdown import render_report
from pamjax.report._readme import README_BEGIN, README_END
from pamjax.report._sections import section_calibration

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    lines = []
    report = reproduce(out, quick=True, log=lines.append)
    return out, report, lines


def test_every_figure_the_report_names_is_a_nonempty_png(report_dir):
    out, report, _ = report_dir
    named = figures(report)
    assert "fig5_step_responses.png" in named and "landscape.png" in named
    markdown = (out / "REPORT.md").read_text()
    for name in named:
        data = (out / name).read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > 10_000, name  # a real figure, not an empty canvas
        assert f"]({name})" in markdown, name


def test_report_json_is_strict_and_matches_the_returned_report(report_dir):
    out, report, _ = report_dir
    text = (out / "report.json").read_text()
    loaded = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert loaded == report
    assert list(loaded["sections"]) == list(SECTIONS)
    assert loaded["failed"] == []
    assert loaded["quick"] is True


def test_every_section_of_a_preset_run_has_data(report_dir):
    _, report, _ = report_dir
    assert {name: data["available"] for name, data in report["sections"].items()} == {
        name: True for name in SECTIONS
    }


def test_a_custom_scenario_has_no_calibration_record_and_says_why(report_dir, paper):
    _, report, _ = report_dir
    data = section_calibration(paper.replace(C2=1.0), None)
    assert data["available"] is False and "custom scenario" in data["reason"]
    assert data["used"]["C2"] == 1.0 and "record" not in data
    custom = {**report, "sections": {**report["sections"], "calibration": data}}
    assert f"*Not available:* {data['reason']}." in render_report(custom, summary="")


def test_progress_goes_to_the_log_one_line_per_section_start_and_end(report_dir):
    _, _, lines = report_dir
    assert sum(line.endswith("...") for line in lines) == len(SECTIONS)
    assert lines[-1].startswith("reproduce: wrote")


def test_table_v_numbers_are_eq21_at_the_papers_springs(report_dir, paper):
    _, report, _ = report_dir
    rows = report["sections"]["tables_iv_v"]["table_v"]["rows"]
    ks = jnp.asarray(pv.TABLE_KS)
    expected = np.asarray(jax.vmap(pamjax.total_cost, in_axes=(0, None))(ks, paper))
    ours = np.array([r["pamjax"] for r in rows])
    np.testing.assert_allclose(ours, expected, rtol=1e-9)
    np.testing.assert_allclose([r["paper"] for r in rows], pv.TABLE_V_SIM)
    np.testing.assert_allclose([r["diff"] for r in rows], ours - np.asarray(pv.TABLE_V_SIM))


def test_table_iv_metrics_come_from_simulate(report_dir, paper):
    _, report, _ = report_dir
    row = report["sections"]["tables_iv_v"]["table_iv"]["rows"][1]
    sim = pamjax.simulate(row["k"], paper)
    assert row["k"] == pv.TABLE_KS[1]
    assert row["overshoot_rad"]["pamjax"] == pytest.approx(sim.metrics["overshoot_rad"])
    assert row["delay_time_ms"]["pamjax"] == pytest.approx(1000 * sim.metrics["delay_time_s"])
    # The paper's K = 8000 never settles: kept as a flag, not as an infinite number in the JSON.
    last = report["sections"]["tables_iv_v"]["table_iv"]["rows"][-1]["settling_time_ms"]
    assert last["paper_never"] is True and last["paper"] is None and last["diff"] is None


def test_additional_experiments_pick_the_cheapest_spring(report_dir, paper):
    _, report, _ = report_dir
    experiments = report["sections"]["additional"]["experiments"]
    assert [e["xd"] for e in experiments] == [*pv.ADDITIONAL_XDS, pv.ADDITIONAL_LOAD_XD]
    assert experiments[-1]["M"] == pv.ADDITIONAL_LOAD_KG
    loaded = paper.replace(M=pv.ADDITIONAL_LOAD_KG, xd=pv.ADDITIONAL_LOAD_XD)
    costs = [float(pamjax.total_cost(k, loaded)) for k in pv.ADDITIONAL_KS]
    assert experiments[-1]["best_k_pamjax"] == pv.ADDITIONAL_KS[int(np.argmin(costs))]
    assert [r["total_error_rad"] for r in experiments[-1]["rows"]] == pytest.approx(costs)


def test_units_section_compares_both_presets(report_dir):
    _, report, _ = report_dir
    readings = report["sections"]["units"]["readings"]
    assert readings["paper"]["m"] == pamjax.preset("paper").m
    assert readings["si"]["m"] == pamjax.preset("si").m
    si_costs = [float(pamjax.total_cost(k, pamjax.preset("si"))) for k in pv.TABLE_KS]
    assert readings["si"]["table_v_costs"] == pytest.approx(si_costs, rel=1e-9)


def test_calibration_section_quotes_the_presets_record(report_dir):
    _, report, _ = report_dir
    cal = report["sections"]["calibration"]
    paper = pamjax.preset("paper")
    assert cal["used"]["C2"] == paper.C2 and cal["used"]["horizon_s"] == paper.horizon
    assert cal["record"] == pamjax.calibration_record("paper") and cal["record"]["command"]


def test_readme_table_is_generated_from_the_report(report_dir, capsys):
    out, report, _ = report_dir
    grid = report["sections"]["grid"]
    table = pamjax.readme_table(report)
    assert f"{grid['k_opt']:.1f}" in table
    for row in report["sections"]["tables_iv_v"]["table_v"]["rows"]:
        assert f"{row['pamjax']:.3f}" in table
    assert cli_main(["readme-table", str(out / "report.json")]) == 0
    assert capsys.readouterr().out.strip() == table
    assert cli_main(["readme-table", str(out / "report.json"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"table": table, "updated": None}


def test_readme_update_rewrites_only_the_generated_block(report_dir, tmp_path, capsys):
    out, report, _ = report_dir
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{README_BEGIN}\nold table\n{README_END}\n\n## after\n")
    argv = ["readme-table", str(out / "report.json"), "--update", str(readme)]
    assert cli_main(argv) == 0
    text = readme.read_text()
    assert "old table" not in text and pamjax.readme_table(report) in text
    assert text.startswith("# title\n\n") and text.endswith(f"{README_END}\n\n## after\n")
    assert cli_main(argv) == 0
    assert readme.read_text() == text  # idempotent
    readme.write_text("no markers\n")
    capsys.readouterr()
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "GENERATED" in err


def test_readme_table_missing_file_exits_2(tmp_path, capsys):
    assert cli_main(["readme-table", str(tmp_path / "nope.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.json" in err


def test_paper_values_are_self_consistent():
    # Eq 23 on Table VI's B0 column gives Table VII's B0 entry.
    assert pv.table_vi_sensitivity_b0() == pytest.approx(pv.TABLE_VII["B0"], abs=5e-4)
    assert len(pv.TABLE_V_SIM) == len(pv.TABLE_KS) == len(pv.TABLE_V_PROTOTYPE)
    assert all(len(v) == len(pv.TABLE_KS) for v in pv.TABLE_IV_SIM.values())
    assert len(pv.TABLE_III_STARTS) == len(pv.TABLE_III_K_OPT)


def test_cli_reproduce_json_and_bad_output_dir(tmp_path, capsys):
    out = tmp_path / "cli"
    assert cli_main(["reproduce", "--out", str(out), "--quick", "--json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)  # stdout is exactly one JSON object; progress is on stderr
    assert data["figures"] == figures(load_report(out / "report.json"))
    assert "reproduce [1/" in captured.err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli_main(["reproduce", "--out", str(blocker / "sub"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write to --out" in err


def test_table_iii_rows_are_honest_gdm_results(report_dir, paper):
    _, report, _ = report_dir
    data = report["sections"]["table_iii"]
    assert data["available"] and "fig4_convergence.png" in data["figures"]
    assert [r["k_start"] for r in data["rows"]] == list(pv.TABLE_III_STARTS)
    for row in data["rows"]:
        assert row["cost"] == pytest.approx(float(pamjax.total_cost(row["k_opt"], paper)), rel=1e-9)
        assert row["diff_k_opt"] == pytest.approx(row["k_opt"] - row["paper_k_opt"])
        assert 1 <= row["iterations_to_best"] <= row["iterations"]
        gap = (row["cost"] - data["grid_cost"]) / data["grid_cost"]
        assert row["gap_to_grid_rel"] == pytest.approx(gap)


def test_grad_check_section_matches_its_points(report_dir):
    _, report, _ = report_dir
    data = report["sections"]["grad_check"]
    assert data["available"] and data["figures"] == ["grad_check.png"]
    points = data["points"]
    assert data["summary"]["n_points"] == len(points) == 25  # --quick
    assert data["summary"]["n_flagged"] == sum(p["kink"] for p in points)


def test_sensitivity_section_has_both_modes_beside_table_vii(report_dir):
    _, report, _ = report_dir
    data = report["sections"]["sensitivity"]
    assert list(data["modes"]) == ["matched", "mismatch"]
    rows = {r["param"]: r for r in data["table_vii"]}
    assert {p: r["paper"] for p, r in rows.items()} == pv.TABLE_VII
    # K0 and K enter eq 8 only as their sum: in matched mode K* shifts by exactly -dK0.
    assert rows["K0"]["pamjax"]["matched"] == pytest.approx(1.0, abs=1e-6)
    for mode in data["modes"]:
        assert rows["B0"]["diff"][mode] == pytest.approx(rows["B0"]["pamjax"][mode] - 4.175)
    assert data["table_vi"]["paper"] == list(pv.TABLE_VI_K_SHIFTS_B0)


def test_a_section_that_raises_is_recorded_and_the_cli_exits_1(tmp_path, monkeypatch, capsys):
    def broken(*_args):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(pamjax.report._sections, "section_fig5", broken)
    out = tmp_path / "broken"
    assert cli_main(["reproduce", "--out", str(out), "--quick"]) == 1
    err = capsys.readouterr().err
    assert "run failed: sections failed: fig5" in err
    report = load_report(out / "report.json")
    assert report["failed"] == ["fig5"]
    assert "simulated failure" in report["sections"]["fig5"]["error"]
    assert report["sections"]["tables_iv_v"]["available"]  # the other sections still ran
    assert "**Failed:** `RuntimeError: simulated failure`" in (out / "REPORT.md").read_text()


def test_import_pamjax_loads_neither_the_report_nor_matplotlib():
    # A fresh interpreter: the test process itself has long imported both.
    code = (
        "import sys, pamjax\n"
        "heavy = [m for m in sys.modules if m.split('.')[0] == 'matplotlib'\n"
        "         or m.startswith(('pamjax.report', 'pamjax.plots', 'pamjax.cli'))]\n"
        "assert not heavy, heavy\n"
        "assert callable(pamjax.reproduce) and callable(pamjax.readme_table)\n"
        "assert 'pamjax.report' in sys.modules  # loaded on first use, by name\n"
        "assert 'reproduce' in dir(pamjax)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_readings_section_measures_the_stored_fits(report_dir):
    """The report's readings section: the quick readings, each one's Table V recomputed from its
    stored fit, its rows in REPORT.md and its figure."""
    import pamjax.readings as pr
    from pamjax.report._readings import FIGURE, QUICK_READINGS

    out, report, _ = report_dir
    data = report["sections"]["readings"]
    assert [e["name"] for e in data["readings"]] == list(QUICK_READINGS)
    ks = jnp.asarray(pv.TABLE_KS)
    for entry in data["readings"]:
        s = pr.reading_scenario(entry["name"])
        costs = np.asarray(jax.vmap(pamjax.total_cost, in_axes=(0, None))(ks, s))
        np.testing.assert_allclose([r["cost"] for r in entry["table_v"]], costs, rtol=1e-9)
        assert f"| {entry['name']} |" in (out / "REPORT.md").read_text()
    assert FIGURE in figures(report)


def test_readings_section_is_left_out_for_another_scenario(paper, tmp_path):
    from pamjax.report._readings import section_readings

    data = section_readings(paper.replace(C2=1.0), "paper", True, tmp_path)
    assert data["available"] is False and "paper preset" in data["reason"]
    assert section_readings(paper, None, True, tmp_path)["available"] is False
