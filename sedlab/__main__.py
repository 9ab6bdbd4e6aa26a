"""`python -m sedlab ...`: the lab's command line."""

from sedlab.cli import main

raise SystemExit(main())
