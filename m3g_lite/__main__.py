"""``python -m m3g_lite VERB``: every job of the course (see ``--help``)."""
from .cli import main

raise SystemExit(main())
