"""``python -m m3g_lite VERB``: every job of the course (see ``--help``)."""
import gc

from .cli import main

code = main()
# At exit Python's cycle collector walks every object still alive (0.5 s of a fresh `generate`, 0.7 s of a bare
# `import torch`, on this project's 2-core machine). Frozen objects are skipped: their memory goes back to the
# system with the process, and the verb's files are already written and closed.
gc.freeze()
raise SystemExit(code)
