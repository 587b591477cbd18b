"""`python -m tendax.cli` runs the command line (as `tendax` and `python -m tendax`)."""

from ._main import main

raise SystemExit(main())
