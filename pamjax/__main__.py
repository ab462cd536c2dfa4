from pamjax.cli import main

raise SystemExit(main())
