"""`python -m pamjax.hardware.rehost`: the real board's firmware rehosted (`pamjax.cli._rehost`)."""

import sys

from ...cli._rehost import main

sys.exit(main())
