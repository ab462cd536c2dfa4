"""The report's model-readings section: the `pamjax.readings` study (every reading's stored Table V
fit, measured on Tables III, IV, VI and VII), its table and its figure.

The readings are built on the `paper` preset, so a report of another scenario leaves the section
out and says why. A quick report (tests) evaluates two readings with coarse searches.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import readings
from ..model._scenario import Scenario

#: The readings and search settings of a quick report: the paper and the closest to Table IV.
QUICK_READINGS = ("paper", "omit_K1B1")
QUICK_OPTIONS = {"grid_n": 201, "n_fine": 5, "max_iter": 60}
FIGURE = "readings.png"


def section_readings(scenario: Scenario, preset_name: str | None, quick: bool, out: Path):
    """The study's JSON object (`pamjax readings --json`) and its figure, or why it is missing."""
    fits = readings.load_fits()
    if preset_name != "paper" or scenario != readings.reading_scenario("paper", fits):
        return {
            "available": False,
            "reason": "the readings are fitted on the paper preset, and this report's scenario "
            "is another one",
        }
    names = QUICK_READINGS if quick else readings.NAMES
    options = QUICK_OPTIONS if quick else {}
    result = readings.study([readings.get(n) for n in names], fits, **options)
    data: dict[str, Any] = result.to_dict()
    readings.plot(data, out / FIGURE)
    data["figures"] = [FIGURE]
    return data


def render(data: dict[str, Any]) -> list[str]:
    """The section's markdown lines (the heading is the report's)."""
    return readings.markdown(data).splitlines()
