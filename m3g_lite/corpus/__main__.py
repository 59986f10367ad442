"""``python -m m3g_lite.corpus make-samples OUT_DIR``: the course CLI's corpus verb, on its own."""
from ..cli import main

raise SystemExit(main())
