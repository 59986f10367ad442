"""``python -m m3g_lite.corpus make-samples OUT_DIR``: the corpus verb on its own."""
from .build import main_make_samples

raise SystemExit(main_make_samples())
