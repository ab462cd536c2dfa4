"""The report's model-readings section: the `pamjax.readings` study (every reading's stored Table V
fit, measured on Tables III, IV, VI and VII), its table and its figure.

The readings are built on the `paper` preset, so a report of another scenario leaves the section
out and says why. A quick report (tests) evaluates two readings with coarse searches. A full
report quotes the stored evaluation once a live subset has reproduced it (`readings._record`:
the section's `evaluation` says which rows are stored and which live), or with `live` evaluates
every reading.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import readings
from ..model._scenario import Scenario
from ..readings import _record

#: The readings and search settings of a quick report: the paper and the closest to Table IV.
QUICK_READINGS = ("paper", "omit_K1B1")
QUICK_OPTIONS = {"grid_n": 201, "n_fine": 5, "max_iter": 60}
FIGURE = "readings.png"


def section_readings(
    scenario: Scenario, preset_name: str | None, quick: bool, out: Path, live: bool = False
):
    """The study's JSON object (`pamjax readings --json`) and its figure, or why it is missing."""
    fits = readings.load_fits()
    if preset_name != "paper" or scenario != readings.reading_scenario("paper", fits):
        return {
            "available": False,
            "reason": "the readings are fitted on the paper preset, and this report's scenario "
            "is another one",
        }
    if quick:
        result = readings.study([readings.get(n) for n in QUICK_READINGS], fits, **QUICK_OPTIONS)
    else:
        result = _record.checked_study(readings.READINGS, fits, live=live)
    data: dict[str, Any] = result.to_dict()
    readings.plot(data, out / FIGURE)
    data["figures"] = [FIGURE]
    return data


def render(data: dict[str, Any]) -> list[str]:
    """The section's markdown lines (the heading is the report's)."""
    return readings.markdown(data).splitlines()
