"""``python -m slamviz`` is the ``slamviz`` command."""

from slamviz.cli import main

raise SystemExit(main())
