"""One pose in 3D that a student can turn with the mouse, or its picture where nobody can.

:func:`show_pose` builds the same scene as :mod:`m3g_lite.render` (bones coloured by body part, the
checkerboard floor, the camera in front of the body) and hands it to pyvista's Jupyter backend, which
the notebook's one setup call chose (:func:`m3g_lite.runtime.setup`):

* ``"trame"`` in a person's JupyterLab (``make lab``): an interactive view. The scene lives in the
  kernel; trame (Kitware's web framework, which pyvista uses for this) serves it on a local port and
  JupyterLab shows it in an iframe. Dragging turns the camera, the wheel zooms; VTK renders each new view
  offscreen in the kernel and sends the image (server-side rendering, so the browser needs no WebGL).
* ``"static"`` under nbval, in CI and for the course site: the same scene as a PNG, so stored outputs
  stay small and the site needs no kernel.

Where VTK cannot render (no EGL / OSMesa: :func:`m3g_lite.render.can_render_offscreen` failed) the view
falls back to the matplotlib still of :func:`m3g_lite.render.still_image`, as every render does.

Shapes: T frames, J = 55 joints, H x W pixels.
"""
from __future__ import annotations

import os

import numpy as np

from .render import DEFAULT_SIZE, Camera, _choose_backend, _floor_height, _VtkScene, still_image

__all__ = ["INTERACTIVE_BACKENDS", "show_pose", "pose_plotter"]

# pyvista Jupyter backends that send a live view (the rest send a picture)
INTERACTIVE_BACKENDS = ("trame", "server", "client")


def pose_plotter(motion, frame: int = 0, size=DEFAULT_SIZE, camera: Camera | None = None):
    """A pyvista ``Plotter`` holding pose ``frame`` of ``motion`` (the floor from the whole clip): show it,
    screenshot it, or add to it. Call only after :func:`m3g_lite.render.can_render_offscreen` passed."""
    if not 0 <= frame < len(motion):
        raise ValueError(f"frame {frame} outside the clip's {len(motion)} frames")
    joints = motion.joints()  # (T, J, 3)
    scene = _VtkScene(tuple(int(v) for v in size), _floor_height(joints), joints[:, 0], camera or Camera())
    scene.pose(joints[frame], joints[frame, 0])
    return scene.plotter


def _secret_for_trame_server() -> None:
    """Give pyvista's Jupyter trame server a random key before it starts. The server's websocket asks every
    client for a key (wslink's ``authKey``), and the default is public ("wslink-secret"), so any page open
    in the person's browser, or any user of a shared machine, could connect to the kernel's scene. A key made
    per kernel (``secrets``) closes that; the iframe's URL carries it (:func:`_with_secret`). A server that
    is already running keeps the key it started with."""
    import secrets

    import pyvista as pv
    from trame_pyvista.widgets import get_server

    server = get_server(pv.global_theme.trame.jupyter_server_name)
    if not server.running and getattr(server, "_running_stage", 0) == 0:
        server.cli.set_defaults(authKey=secrets.token_urlsafe(24))


def _with_secret(viewer, src, **kwargs):
    """pyvista's widget for the live view, its iframe URL carrying the server's key (``secret=``: the trame
    client reads it from the URL, connects with it, and removes it from the address it shows)."""
    from trame_pyvista.jupyter import Widget
    from trame_server.protocol import CoreServer

    for url_only in ("host", "protocol"):  # pyvista passes them to its URL builder; the widget takes neither
        kwargs.pop(url_only, None)
    return Widget(viewer, f"{src}&secret={CoreServer.authentication_token}", **kwargs)


def show_pose(motion, frame: int = 0, size=DEFAULT_SIZE, camera: Camera | None = None,
              backend: str | None = None):
    """Show pose ``frame`` of ``motion`` in the notebook: live (drag to turn it) with an interactive pyvista
    backend, a picture otherwise. ``backend``: a pyvista Jupyter backend; default the one the setup call
    chose (``PYVISTA_JUPYTER_BACKEND``). Returns what pyvista returns (the widget of a live view)."""
    backend = backend or os.environ.get("PYVISTA_JUPYTER_BACKEND", "static")
    from IPython.display import display
    from PIL import Image

    if _choose_backend("auto") != "pyvista":  # no working VTK here: never touch it in-process
        display(Image.fromarray(still_image(motion, frame, size, camera, backend="matplotlib")))
        return None
    plotter = pose_plotter(motion, frame, size, camera)
    if backend == "trame":
        _secret_for_trame_server()
        return plotter.show(jupyter_backend=backend, return_viewer=True, jupyter_kwargs={"handler": _with_secret})
    if backend in INTERACTIVE_BACKENDS:
        return plotter.show(jupyter_backend=backend, return_viewer=True)
    image = np.asarray(plotter.screenshot(return_img=True))[..., :3].copy()  # (H, W, 3)
    plotter.close()
    display(Image.fromarray(image))
    return None
