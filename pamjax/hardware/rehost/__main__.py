"""`python -m pamjax.hardware.rehost` (the command is in pamjax.cli._rehost)."""

import sys

from pamjax.cli._rehost import main

sys.exit(main())
