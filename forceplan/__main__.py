from forceplan.cli import main

raise SystemExit(main())
