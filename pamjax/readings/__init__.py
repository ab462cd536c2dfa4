"""Model readings of the paper: which reading of its equations reproduces which of its tables.

Where the paper is silent or ambiguous (the controller's model, the timing of the loop, eq 14's
sign, the damping law, the valve, the integration), each reading is a scenario: the `paper`
preset plus a few static fields (docs/readings.md). Each is fitted to Table V alone and then
measured on Tables III, IV, VI and VII.

    import pamjax.readings as pr
    s = pr.reading_scenario("omit_K1B1_sub10")        # the fitted scenario: use it anywhere
    result = pr.study()                               # all readings, stored fits (minutes)
    print(pr.markdown(result.to_dict()))
"""

from . import _fits
from ._evaluate import Evaluation as Evaluation
from ._evaluate import evaluate as evaluate
from ._evidence import critical_spring as critical_spring
from ._evidence import euler_stability as euler_stability
from ._evidence import holding_pressure as holding_pressure
from ._evidence import mean_times as mean_times
from ._evidence import settling_delay_search as settling_delay_search
from ._fits import Fit as Fit
from ._fits import load_fits as load_fits
from ._registry import NAMES as NAMES
from ._registry import READINGS as READINGS
from ._registry import Reading as Reading
from ._registry import get as get
from ._report import markdown as markdown
from ._report import plot as plot
from ._study import StudyResult as StudyResult
from ._study import study as study


def reading_scenario(name: str, fits=None):
    """The fitted scenario of reading `name` (stored fits unless `fits` is given)."""
    return _fits.scenario(get(name), _fits.load_fits() if fits is None else fits)
