"""The evaluation over rigs (`benchmarks/rig_pick.py`): its judgement, and one small case: the
README workflow on the emulated paper-rig without its random sensor noise (the effects and the
quantisation kept, so the case repeats), then the pick and its catalogue neighbours measured on
the rig at the held-out target, ten times faster than real time.
"""

import pytest

from benchmarks import rig_pick


def _rows(rig, sim):
    return [
        {"k": k, "rig_total_rad": r, "simulation_total_rad": s}
        for k, r, s in zip((100.0, 200.0, 300.0), rig, sim, strict=True)
    ]


def test_the_judgement():
    ok = rig_pick.judge("r", "", 1.0, _rows([18.0, 12.3, 12.0], [17.0, 12.0, 12.5]), 200.0)
    assert ok["best"] == 300.0 and ok["pick_holds"] and ok["simulation_holds"]
    assert ok["median_abs_rig_minus_simulation_rad"] == pytest.approx(0.5)
    far = rig_pick.judge("r", "", 1.0, _rows([18.0, 12.7, 12.0], [17.0, 10.0, 13.2]), 200.0)
    # 0.7 rad > max(0.5, 5 % of 12); the median gap is 1.2 rad
    assert not far["pick_holds"] and not far["simulation_holds"]
    missing = rig_pick.judge("r", "", 1.0, _rows([18.0, 12.7, 12.0], [17.0, 10.0, 13.2]), 150.0)
    assert not missing["pick_holds"]


def test_the_pick_holds_on_the_quiet_paper_rig(tmp_path):
    spec = rig_pick.RIGS["paper-rig-quiet"]
    entry = rig_pick.evaluate("paper-rig-quiet", spec, tmp_path, 10.0, around=1)
    print(rig_pick.markdown([entry]))
    assert entry["pick_holds"], entry
    assert entry["simulation_holds"], entry
