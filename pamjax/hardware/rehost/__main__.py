"""`python -m pamjax.hardware.rehost`: the command is in `pamjax.cli._rehost`."""

from pamjax.cli._rehost import main

raise SystemExit(main())
