"""`python -m grading SUBMISSIONS... --out DIR [--verify]`: the same as `sedlab grade`."""

from grading.cli import main

raise SystemExit(main())
