from resadapt.cli import main

raise SystemExit(main())
