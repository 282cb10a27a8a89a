from tacit.cli import main

raise SystemExit(main())
