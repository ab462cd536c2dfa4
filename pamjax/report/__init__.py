"""The reproduction report: the paper's tables and figures recomputed, beside its numbers.

`reproduce(out_dir, scenario)` (`_reproduce`) runs every section (`_sections`, `_readings`) and
writes `REPORT.md` (`_markdown`), `report.json` and the PNGs into `out_dir`; `load_report` reads
a report.json back; `readme_table` renders the README's comparison table
from it (`pamjax readme-table DIR/report.json [--update README.md]`).

`import pamjax` does not import this package (it loads matplotlib); `pamjax.reproduce` and
`pamjax.readme_table` import it on first use.
"""

from __future__ import annotations

from ._readme import readme_table as readme_table
from ._readme import update_readme as update_readme
from ._reproduce import RUN_FILES as RUN_FILES
from ._reproduce import SECTIONS as SECTIONS
from ._reproduce import figures as figures
from ._reproduce import load_report as load_report
from ._reproduce import reproduce as reproduce
