"""The 3D view to turn (m3g_lite.view3d) and the setup call that picks its backend (m3g_lite.runtime)."""
from pathlib import Path

import numpy as np
import pytest

from m3g_lite import render, runtime, view3d
from m3g_lite.motion import Motion

import netns  # tests/netns.py

SIZE = (160, 128)
ROOT = Path(__file__).resolve().parents[1]


def raised_arm(T=3):
    poses = np.zeros((T, 55, 3))
    poses[1:, 17, 2] = -np.radians(80)  # right shoulder about -z: the right arm up from frame 1
    return Motion(poses=poses, expressions=np.zeros((T, 100)), trans=np.zeros((T, 3)))


needs_vtk = pytest.mark.skipif(not render.can_render_offscreen()[0], reason="VTK cannot render offscreen here")


@needs_vtk
def test_the_view_holds_the_scene_of_the_still_image():
    m = raised_arm()
    plotter = view3d.pose_plotter(m, frame=1, size=SIZE)
    plotter.render()
    shot = np.asarray(plotter.screenshot(return_img=True))[..., :3].astype(int)
    plotter.close()
    still = render.still_image(m, frame=1, size=SIZE, backend="pyvista").astype(int)
    assert shot.shape == still.shape and np.abs(shot - still).max() <= 2  # same scene, same camera
    other = render.still_image(m, frame=0, size=SIZE, backend="pyvista").astype(int)
    assert np.abs(shot - other).mean() > 0.5  # and it is frame 1's pose, not any pose


@needs_vtk
def test_static_backend_displays_a_picture(monkeypatch):
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda obj: shown.append(obj))
    assert view3d.show_pose(raised_arm(), frame=1, size=SIZE, backend="static") is None
    assert len(shown) == 1 and shown[0].size == SIZE  # a PIL image of the asked size


def test_no_vtk_falls_back_to_the_matplotlib_still(monkeypatch):
    monkeypatch.setattr(render, "can_render_offscreen", lambda timeout=60: (False, "no OpenGL (test)"))
    monkeypatch.setattr(render, "_FALLBACK_SAID", True)
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda obj: shown.append(obj))
    monkeypatch.setattr(view3d, "pose_plotter", lambda *a, **k: pytest.fail("VTK touched without a passing probe"))
    view3d.show_pose(raised_arm(), frame=1, size=SIZE, backend="trame")
    assert len(shown) == 1 and shown[0].size == SIZE


def test_a_frame_outside_the_clip_is_refused():
    with pytest.raises(ValueError, match="outside the clip's 3 frames"):
        view3d.pose_plotter(raised_arm(), frame=3)


@pytest.mark.parametrize("env, headless, expected", [
    ({"CI": "true"}, None, "static"),                     # CI: pictures
    ({"PYVISTA_OFF_SCREEN": "true"}, None, "static"),     # make test / nbval
    ({"PYVISTA_OFF_SCREEN": "false"}, None, "trame"),     # make lab: live
    ({"PYVISTA_JUPYTER_BACKEND": "client"}, False, "client"),  # a person's own choice is kept
    ({"PYVISTA_JUPYTER_BACKEND": "client", "CI": "1"}, None, "static"),  # but never under CI
])
def test_setup_picks_the_3d_backend(monkeypatch, env, headless, expected):
    for k in ("CI", "PYVISTA_OFF_SCREEN", "PYVISTA_JUPYTER_BACKEND"):
        monkeypatch.delenv(k, raising=False)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    import torch

    threads = torch.get_num_threads()
    try:
        assert runtime.setup(threads=1, headless=headless).jupyter_backend == expected
    finally:
        torch.set_num_threads(threads)


# ------------------------------------------------------------------ slides (m3g_lite.slides)
from m3g_lite import slides  # noqa: E402


def _colour_rows(img):
    """Rows holding body-part colours (saturated; background, floor and labels are grey)."""
    rgb = img.astype(int)
    return np.flatnonzero(((rgb.max(-1) - rgb.min(-1)) > 60).any(1))


@needs_vtk
@pytest.mark.parametrize("k, least", [(1, 0.75), (3, 0.55)])
def test_a_slide_is_filled_by_the_skeleton_under_readable_labels(tmp_path, k, least):
    """One arm held out sideways in three narrow panels is the hardest case: the camera stays centred on the
    pelvis, so the arm's side sets the width and the body takes a little over half of it (0.57 measured)."""
    m = raised_arm(4)
    size = (640, 368)
    labels = [f"clip {i}" for i in range(k)]
    img = slides.slide_frames([m] * k, labels, size=size)[1]  # frame 1: the arm up, the clip's tallest pose
    band = slides._band(size, labels)
    assert img.shape[0] == size[1] and img.shape[1] <= size[0]
    rows = _colour_rows(img)
    assert rows.min() > band, "the skeleton reaches into the label band"
    assert rows.max() < size[1] - 1, "the skeleton is cut at the bottom"
    pw = img.shape[1] // k
    fill_h = (rows.max() - rows.min() + 1) / (size[1] - band)
    fill_w = max(np.ptp(_colour_rows(img[:, i * pw:(i + 1) * pw].transpose(1, 0, 2))) + 1 for i in range(k)) / pw
    # the tighter of the two extents fills the frame: height for one wide panel, width for three narrow ones
    assert least <= max(fill_h, fill_w) and fill_h <= 0.95 and fill_w <= 0.95, (fill_h, fill_w)
    dark = (img[:band].max(-1) < 80)  # label text: near-black pixels in the band
    for i in range(k):
        cols = np.flatnonzero(dark[:, i * pw:(i + 1) * pw].any(0))
        assert len(cols) and dark[:, i * pw:(i + 1) * pw].sum(0).max() >= 0.3 * band * 0.62 * 0.5, f"panel {i} has no label"
        assert abs((cols.min() + cols.max()) / 2 - pw / 2) < 0.1 * pw  # centred over its panel


@needs_vtk
def test_the_default_camera_leaves_the_skeleton_smaller():
    """What the slide camera is for: the notebook camera's skeleton is visibly shorter in the same frame."""
    from m3g_lite.data import Beat2Folder

    m = Beat2Folder(ROOT / "data_samples").clips("test")[0].motion.slice(0, 120)  # a speaker, not a test pose
    size = (640, 368)
    height = lambda img: np.ptp(_colour_rows(img))
    notebook = height(render.still_image(m, frame=60, size=size))
    slide = height(slides.slide_frames([m.slice(60, 61)], size=size, camera=slides.fit_camera([m], size))[0])
    assert slide > 1.15 * notebook, (slide, notebook)  # measured: 315 against 244 pixels of 368
    assert slide > 0.8 * size[1]


@needs_vtk
def test_save_slide_and_its_animation(tmp_path):
    m = raised_arm(6)
    m.poses[:, 17, 2] = -np.radians(np.linspace(0, 80, 6))  # the arm rising: six different frames
    png = slides.save_slide([m, m], tmp_path / "s.png", labels=["a", "b"], frame=1, size=(640, 368))
    from PIL import Image

    assert Image.open(png).size == (640, 368)
    gif = slides.save_slide_animation([m, m], tmp_path / "s.gif", labels=["a", "b"], size=(640, 368))
    assert Image.open(gif).n_frames == 6 and gif.stat().st_size < 200_000


def test_slide_inputs_are_checked(tmp_path):
    m = raised_arm(4)
    with pytest.raises(ValueError, match="as .png"):
        slides.save_slide([m], tmp_path / "s.jpg")
    with pytest.raises(ValueError, match="frame 4 outside"):
        slides.save_slide([m], tmp_path / "s.png", frame=4)
    with pytest.raises(ValueError, match="1 labels for 2 clips"):
        slides.slide_frames([m, m], ["only one"])
    with pytest.raises(ValueError, match="no room for 9 panels"):
        slides.slide_frames([m] * 9, size=(128, 96))
    with pytest.raises(ValueError, match="fill must be"):
        slides.fit_camera([m], fill=1.5)
    assert not list(tmp_path.iterdir())


@needs_vtk
def test_slide_command(tmp_path, capsys):
    from PIL import Image

    from m3g_lite.cli import main

    npz = ROOT / "data_samples" / "smplxflame_30" / "1_kal_0_1_1.npz"
    out = tmp_path / "s.png"
    assert main(["slide", str(npz), str(npz), "-o", str(out), "--labels", "ground truth", "again",
                 "--frame", "30", "--size", "640", "368"]) == 0
    assert "frame 30 of 2 clip(s), 640x368" in capsys.readouterr().out
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape == (368, 640, 3)
    band = slides._band((640, 368), ["a"])
    assert np.array_equal(img[band:, :320], img[band:, 320:])  # the same clip twice: identical panels
    assert not np.array_equal(img[:band, :320], img[:band, 320:])  # under their own labels


# In a kernel whose machine has no network (its own network namespace, only loopback): the live view's
# server starts, serves its page on localhost, and nothing is downloaded (trame-vtklocal would fetch VTK's
# WebAssembly build at each server launch; runtime._offline_trame names an empty folder instead), and the
# server's websocket key is the random one the iframe's URL carries, not wslink's public default.
_OFFLINE_CELL = """\
import asyncio, json, os, socket, urllib.request
from m3g_lite import runtime, view3d
from m3g_lite.motion import Motion
rt = runtime.setup(headless=False)
try:
    socket.create_connection(("gitlab.kitware.com", 443), timeout=5)
    online = True
except OSError:
    online = False
widget = view3d.show_pose(Motion.rest(2), frame=1, size=(160, 128))
# the server runs on the kernel's event loop: fetched from a thread, so that the loop serves it meanwhile
page = await asyncio.to_thread(urllib.request.urlopen, widget.src.split("?")[0], timeout=30)
wasm = os.environ["VTK_WASM_DIR_OVERRIDE"]
from urllib.parse import parse_qs, urlsplit
from trame_server.protocol import CoreServer
key = parse_qs(urlsplit(widget.src).query)["secret"][0]
print(json.dumps({"backend": rt.jupyter_backend, "online": online, "status": page.status,
                  "wasm_files": os.listdir(wasm), "key_is_servers": key == CoreServer.authentication_token,
                  "key_is_default": key == "wslink-secret", "key_chars": len(key)}))
"""


@pytest.mark.slow  # a kernel and a trame server: about 7 s
@needs_vtk
@pytest.mark.skipif(runtime._live_backend() != "trame", reason="trame is not installed")
@pytest.mark.skipif(not netns.can_go_offline(), reason="a network namespace needs root, unshare and ip")
def test_the_live_view_works_with_the_network_unreachable(tmp_path):
    import json
    import subprocess
    import sys

    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(_OFFLINE_CELL)]
    nbformat.write(nb, tmp_path / "offline.ipynb")
    run = ("from nbclient import NotebookClient; import nbformat, sys\n"
           "nb = nbformat.read(sys.argv[1], as_version=4)\n"
           "NotebookClient(nb, kernel_name='python3', timeout=300, resources={'metadata': {'path': sys.argv[2]}}).execute()\n"
           "nbformat.write(nb, sys.argv[1])\n")
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("CI", "PYVISTA_OFF_SCREEN",
                                                                           "PYVISTA_JUPYTER_BACKEND")}
    done = subprocess.run([*netns.OFFLINE, sys.executable, "-c", run, str(tmp_path / "offline.ipynb"), str(ROOT)],
                          capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    outputs = nbformat.read(tmp_path / "offline.ipynb", as_version=4).cells[0].outputs
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    said = json.loads(next(line for line in text.splitlines() if line.startswith("{")))
    assert said["key_chars"] >= 32, text  # the server's websocket key: random per kernel, in the iframe's URL
    assert said == {"backend": "trame", "online": False, "status": 200, "wasm_files": [], "key_is_servers": True,
                    "key_is_default": False, "key_chars": said["key_chars"]}, text
