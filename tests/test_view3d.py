"""The 3D view to turn (m3g_lite.view3d) and the setup call that picks its backend (m3g_lite.runtime)."""
import numpy as np
import pytest

from m3g_lite import render, runtime, view3d
from m3g_lite.motion import Motion

SIZE = (160, 128)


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
