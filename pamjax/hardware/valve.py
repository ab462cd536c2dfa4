"""`python -m pamjax.hardware.valve fit|load`: the valve map (`pamjax.cli._valve`)."""

import sys

from ..cli._valve import main

if __name__ == "__main__":
    sys.exit(main())
