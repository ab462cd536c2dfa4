"""`python -m pamjax.validate`: replay a spring on the rig (`pamjax.cli._validate`)."""

import sys

from .cli._validate import build_parser, main, run  # noqa: F401 (this module's API)

if __name__ == "__main__":
    sys.exit(main())
