from flexchain_tools.cli import main

raise SystemExit(main())
