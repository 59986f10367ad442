"""m3g_lite: a compact, readable reimplementation of M3G (Yin, Tsui and Hui, IJCAI 2025).

The README maps every paper equation to its module. The setup call of every notebook is
:func:`m3g_lite.setup`. Submodules load on first use (``import m3g_lite; m3g_lite.audio``
works), so importing the package itself loads neither torch nor librosa.
"""
from ._env import configure_environment as _configure_environment

_configure_environment()  # cache folders and headless settings, before librosa/pyvista load

from .runtime import approx, setup  # noqa: E402
from .errors import DataError  # noqa: E402

__version__ = "0.1.0"
__all__ = ["setup", "approx", "load_clip", "DataError", "__version__"]


def __getattr__(name):
    """``m3g_lite.<submodule>`` on first use (PEP 562): the package import stays light."""
    import importlib

    try:
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as e:
        if e.name != f"{__name__}.{name}":
            raise  # the submodule exists and failed to import something: say that, not "no attribute"
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None


def __dir__():
    """The package's names and its submodules (``m3g_lite.<TAB>`` lists ``tokenizer``, ``predictor``, ...)."""
    import pkgutil

    return sorted(set(globals()) | {m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")})


def load_clip(npz_path, wav_path=None, textgrid_path=None):
    """One clip aligned frame by frame: see :func:`m3g_lite.data.load_clip`."""
    from .data import load_clip as _load_clip

    return _load_clip(npz_path, wav_path, textgrid_path)
