from nacjax.cli import main

raise SystemExit(main())
