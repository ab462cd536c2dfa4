"""`python -m pamjax.validate --port PORT --spring-k K --out DIR`: replay the chosen spring on the
rig and compare with the simulation.

The command lives in `pamjax.cli._validate` (on `pamjax.cli._common`, like every entry point);
this module keeps `python -m pamjax.validate` and `pamjax.validate.main(argv)`.
"""

import sys

from .cli._validate import build_parser, main, run

__all__ = ["build_parser", "main", "run"]

if __name__ == "__main__":
    sys.exit(main())
