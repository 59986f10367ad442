"""m3g_lite: a compact, readable reimplementation of M3G (Yin, Tsui and Hui, IJCAI 2025).

The data layer (this issue): ``rotations``, ``skeleton``, ``motion``, ``audio``,
``text``, ``data``; pictures in ``viz``, ``render`` and ``widgets``; the setup
call of every notebook is :func:`m3g_lite.setup`.
"""
from ._env import configure_environment as _configure_environment

_configure_environment()  # cache folders and headless settings, before librosa/pyvista load

from .runtime import setup  # noqa: E402
from .errors import DataError  # noqa: E402

__version__ = "0.1.0"
__all__ = ["setup", "load_clip", "DataError", "__version__"]


def load_clip(npz_path, wav_path=None, textgrid_path=None):
    """One clip aligned frame by frame: see :func:`m3g_lite.data.load_clip`."""
    from .data import load_clip as _load_clip

    return _load_clip(npz_path, wav_path, textgrid_path)
