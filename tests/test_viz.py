"""Figures, renders, animations and the frame scrubber (viz, render, widgets)."""
import shutil
import subprocess

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from m3g_lite import DataError, render, video, viz  # noqa: E402
from m3g_lite.motion import Motion  # noqa: E402
from m3g_lite.skeleton import JOINT_NAMES  # noqa: E402

SIZE = (160, 128)  # small and fast; multiples of 16
SR = 16000


def waving_motion(T=10, amp=1.0):
    """Right elbow (19) bending as a sine: a clip whose silhouette changes every frame."""
    poses = np.zeros((T, 55, 3))
    poses[:, 19, 1] = amp * np.sin(2 * np.pi * np.arange(T) / T)
    return Motion(poses=poses, expressions=np.zeros((T, 100)), trans=np.zeros((T, 3)))


def arm_raised_motion(T=2):
    """Frame 0 rest pose, frame 1 right arm raised 80 degrees (right_shoulder (17) about -z)."""
    poses = np.zeros((T, 55, 3))
    poses[1:, 17, 2] = -np.radians(80)
    return Motion(poses=poses, expressions=np.zeros((T, 100)), trans=np.zeros((T, 3)))


def tone(seconds=1.0, hz=220.0):
    t = np.arange(int(seconds * SR)) / SR
    return (0.5 * np.sin(2 * np.pi * hz * t) * (t % 0.25 < 0.08)).astype(np.float32)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(params=["auto", "matplotlib"])
def backend(request):
    return request.param


# ------------------------------------------------------------------ probe
def test_probe_returns_bool_and_message_and_is_cached():
    ok, why = render.can_render_offscreen()
    assert isinstance(ok, bool) and isinstance(why, str) and why
    assert render.can_render_offscreen() == (ok, why)


def test_probe_reports_a_crashing_child(monkeypatch):
    monkeypatch.setattr(render, "_PROBE", None)
    monkeypatch.setattr(render, "_PROBE_CODE", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    ok, why = render.can_render_offscreen()
    assert ok is False and "SIGSEGV" in why
    monkeypatch.setattr(render, "_PROBE", None)
    monkeypatch.setattr(render, "_PROBE_CODE", "import time; time.sleep(30)")
    ok, why = render.can_render_offscreen(timeout=1)
    assert ok is False and "did not finish" in why


# ------------------------------------------------------------ render_frames
def test_render_frames_shape_dtype_and_not_blank(backend):
    frames = render.render_frames(waving_motion(10), size=SIZE, every=3, backend=backend)
    assert frames.shape == (4, SIZE[1], SIZE[0], 3) and frames.dtype == np.uint8  # frames 0, 3, 6, 9
    background = frames[0, 0, 0]
    assert (np.abs(frames[0].astype(int) - background).sum(-1) > 30).mean() > 0.02  # skeleton and floor drawn
    # The silhouette moves with the pose: frames 0 (elbow straight) and 3 (bent) differ.
    assert (np.abs(frames[0].astype(int) - frames[1]).sum(-1) > 30).sum() > 20


def _skeleton_mask(img):
    """Pixels of the body-part colours (not white background, not grey floor)."""
    rgb = img.astype(int)
    return (rgb.max(-1) - rgb.min(-1)) > 60  # saturated colour: floor and background are grey


def test_raised_right_arm_shows_on_the_viewers_left(backend):
    """Camera in front of the body: the character's right (-x) is the image's left side."""
    frames = render.render_frames(arm_raised_motion(), size=(240, 192), backend=backend)
    rest, raised = _skeleton_mask(frames[0]), _skeleton_mask(frames[1])
    rows = np.flatnonzero(rest.any(1))
    head_row = rows[0]
    cols = np.flatnonzero(rest.any(0))
    mid = (cols[0] + cols[-1]) // 2
    new = raised & ~rest
    assert new.sum() > 20
    ys, xs = np.nonzero(new)
    assert np.median(xs) < mid  # the raised arm is on the image's left half
    assert ys.min() < head_row + 5  # and it reaches up to the head (y up = image up)


def test_matplotlib_fallback_when_probe_fails(monkeypatch, capsys):
    monkeypatch.setattr(render, "can_render_offscreen", lambda timeout=60: (False, "no OpenGL (test)"))
    monkeypatch.setattr(render, "_FALLBACK_SAID", False)
    frames = render.render_frames(waving_motion(4), size=SIZE, backend="auto")
    assert frames.shape == (4, SIZE[1], SIZE[0], 3)
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "matplotlib" in out and "no OpenGL (test)" in out
    render.render_frames(waving_motion(2), size=SIZE)
    assert capsys.readouterr().out == ""  # said once


def test_camera_follows_only_a_travelling_pelvis(backend):
    T = 2
    m = Motion(poses=np.zeros((T, 55, 3)), expressions=np.zeros((T, 100)), trans=np.array([[0, 0, 0], [0.6, 0, 0]]))
    centre_col = lambda img: np.flatnonzero(_skeleton_mask(img).any(0)).mean()
    fixed = render.render_frames(m, size=SIZE, backend=backend)  # "auto": 0.6 m < 1 m, camera stays
    assert centre_col(fixed[1]) - centre_col(fixed[0]) > 5  # moved to the character's left = image right
    followed = render.render_frames(m, size=SIZE, camera=render.Camera(follow=True), backend=backend)
    assert abs(centre_col(followed[1]) - centre_col(followed[0])) < 2


def test_size_must_be_multiple_of_16():
    with pytest.raises(ValueError, match="multiples of 16"):
        render.render_frames(waving_motion(2), size=(100, 100), backend="matplotlib")


def test_still_image():
    img = render.still_image(waving_motion(10), 5, size=SIZE)
    assert img.shape == (SIZE[1], SIZE[0], 3) and img.dtype == np.uint8


def test_render_is_deterministic(backend):
    m = waving_motion(3)
    a = render.render_frames(m, size=SIZE, backend=backend)
    b = render.render_frames(m, size=SIZE, backend=backend)
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------- save_animation
def test_save_gif_reads_back_all_frames(tmp_path):
    import imageio.v3 as iio
    from PIL import Image

    path = render.save_animation(waving_motion(10), tmp_path / "clip.gif", size=SIZE, every=2)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 5 and frames.shape[1:3] == (SIZE[1], SIZE[0])
    with Image.open(path) as im:
        assert im.info.get("loop") == 0  # loops forever
        total = 0
        for k in range(im.n_frames):
            im.seek(k)
            total += im.info["duration"]
    assert abs(total - 5 * 1000 / 15) <= 10  # real time: 5 frames at 15 fps


def test_gif_delays_keep_real_time():
    d = video.gif_delays_ms(300, 30)
    assert set(d) <= {30, 40} and abs(sum(d) - 10_000) <= 10
    assert video.gif_delays_ms(3, 15) == [70, 60, 70]


def _streams(path):
    """{(codec_type, codec_name)} of a media file: ffprobe, else ffmpeg's own description."""
    ffprobe = shutil.which("ffprobe")
    if ffprobe:
        r = subprocess.run([ffprobe, "-v", "error", "-show_entries", "stream=codec_type,codec_name",
                            "-of", "csv=p=0", str(path)], capture_output=True, text=True, check=True)
        return {tuple(reversed(line.split(","))) for line in r.stdout.split()}
    import imageio_ffmpeg

    r = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    found = set()
    for line in r.stderr.splitlines():
        for kind in ("Video", "Audio"):
            if "Stream #" in line and f"{kind}: " in line:
                found.add((kind.lower(), line.split(f"{kind}: ")[1].split()[0].rstrip(",")))
    return found


def _count_video_frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    next(reader)  # metadata
    return sum(1 for _ in reader)


@pytest.mark.parametrize("audio_kind", ["tuple", "path"])
def test_save_mp4_with_audio_stream(tmp_path, audio_kind):
    from m3g_lite.audio import write_wav

    samples = tone(2.0)  # longer than the 10-frame video: it must be cut
    audio = (samples, SR) if audio_kind == "tuple" else write_wav(tmp_path / "a.wav", samples, SR)
    path = render.save_animation(waving_motion(10), tmp_path / "clip.mp4", audio=audio, size=SIZE)
    streams = _streams(path)
    assert ("video", "h264") in streams and ("audio", "aac") in streams
    assert _count_video_frames(path) == 10


def test_save_mp4_without_audio(tmp_path):
    path = render.save_animation(waving_motion(6), tmp_path / "clip.mp4", size=SIZE)
    assert _streams(path) == {("video", "h264")}
    assert _count_video_frames(path) == 6


def test_unknown_extension_is_a_data_error(tmp_path):
    with pytest.raises(DataError) as e:
        render.save_animation(waving_motion(2), tmp_path / "clip.avi", size=SIZE)
    assert e.value.field == "out" and e.value.expected == ".gif or .mp4" and "clip.avi" in str(e.value)


@pytest.mark.parametrize("ext, encoder", [(".gif", "encode_gif"), (".mp4", "encode_mp4")])
def test_save_is_atomic(tmp_path, monkeypatch, ext, encoder):
    target = tmp_path / f"clip{ext}"
    target.write_bytes(b"previous version")

    def half_written(frames, path, fps, *args):
        path.write_bytes(b"partial")
        raise RuntimeError("disk full (test)")

    monkeypatch.setattr(video, encoder, half_written)
    with pytest.raises(RuntimeError, match="disk full"):
        render.save_animation(waving_motion(3), target, size=SIZE)
    assert target.read_bytes() == b"previous version"
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]  # no temp file left behind


def test_animation_bytes_are_deterministic(tmp_path):
    m = waving_motion(6)
    a = render.save_animation(m, tmp_path / "a.gif", size=SIZE).read_bytes()
    b = render.save_animation(m, tmp_path / "b.gif", size=SIZE).read_bytes()
    assert a == b
    audio = (tone(0.5), SR)
    a = render.save_animation(m, tmp_path / "a.mp4", size=SIZE, audio=audio).read_bytes()
    b = render.save_animation(m, tmp_path / "b.mp4", size=SIZE, audio=audio).read_bytes()
    assert a == b


def test_show_animation_gif_and_video():
    from IPython.display import HTML, Image

    gif = render.show_animation(waving_motion(6), size=SIZE)
    assert isinstance(gif, Image) and gif.data[:6] == b"GIF89a"
    video = render.show_animation(waving_motion(6), audio=(tone(0.3), SR), size=SIZE)
    assert isinstance(video, HTML) and "data:video/mp4;base64," in video.data and "<video" in video.data


# ------------------------------------------------------------------ plots
def test_plot_joint_curves_axes_and_lines():
    m = waving_motion(30)
    fig = viz.plot_joint_curves(m, joints=("right_elbow", "left_knee"))
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time (s)" and "deg" in ax.get_ylabel()
    lines = ax.get_lines()
    assert len(lines) == 2
    assert matplotlib.colors.to_hex(lines[0].get_color()) == viz.PART_COLORS["upper"].lower()
    assert matplotlib.colors.to_hex(lines[1].get_color()) == viz.PART_COLORS["lower"].lower()
    np.testing.assert_allclose(np.max(lines[0].get_ydata()), np.degrees(np.abs(m.poses[:, 19, 1]).max()), rtol=1e-5)
    fig = viz.plot_joint_curves(m, joints=(JOINT_NAMES.index("right_wrist"),), quantity="height")
    assert fig.axes[0].get_ylabel() == "height y (m)"
    with pytest.raises(ValueError, match="unknown joint"):
        viz.plot_joint_curves(m, joints=("elbow",))


def test_plot_speed_audio_rows_and_shared_time_axis():
    m = waving_motion(30)
    fig = viz.plot_speed_audio(m)
    assert len(fig.axes) == 1 and fig.axes[0].get_ylabel() == "speed (m/s)"
    fig = viz.plot_speed_audio(m, audio=tone(1.0), onsets=[0.0, 0.25, 0.5, 0.75],
                               words=[(0.0, 0.4, "hello"), (0.5, 0.9, "world")],
                               annotations=[{"label": "beat", "part": "hands", "start": 3, "end": 12}])
    assert len(fig.axes) == 4
    assert fig.axes[-1].get_xlabel() == "time (s)"
    assert all(ax.get_xlim() == fig.axes[0].get_xlim() for ax in fig.axes)  # shared x, seconds
    assert [t.get_text() for t in fig.axes[2].texts] == ["hello", "world"]
    with pytest.raises(DataError):
        viz.plot_speed_audio(m, annotations=[{"label": "x", "part": "tail", "start": 0, "end": 3}])


def test_plot_speed_audio_computes_onsets_from_a_file(tmp_path):
    from m3g_lite.audio import write_wav

    path = write_wav(tmp_path / "a.wav", tone(1.0), SR)
    fig = viz.plot_speed_audio(waving_motion(30), audio=path)
    assert "onsets" in fig.axes[0].get_title()


def test_motion_beats_are_speed_minima():
    speed = np.abs(np.sin(np.linspace(0, 3 * np.pi, 91)))  # minima at 30, 60
    assert list(viz.motion_beats(speed, sigma=0)) == [30, 60]
    assert len(viz.motion_beats(np.zeros(50))) == 0  # standing still: no beats


def test_pose_plots():
    m = waving_motion(10)
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    art = viz.plot_pose(ax, m.joints()[0])
    art.update(m.joints()[3])
    assert ax.get_zlim()[1] - ax.get_zlim()[0] == pytest.approx(2.0)  # y up is the vertical axis
    fig = viz.skeleton_frames_matplotlib(m, [0, 3, 6])
    assert len(fig.axes) == 3 and fig.axes[1].get_title() == "t = 0.10 s"


# ---------------------------------------------------------------- widgets
@pytest.mark.parametrize("with_audio", [False, True])
def test_scrubber_constructs_and_updates(with_audio):
    from m3g_lite.widgets import FrameScrubber, scrubber

    audio = (tone(0.4), SR) if with_audio else None
    s = scrubber(waving_motion(10), audio=audio, size=SIZE, backend="matplotlib")
    assert isinstance(s, FrameScrubber)
    first_pose, first_line = bytes(s.image.value), bytes(s.timeline.value)
    s.slider.value = 3  # elbow bent (frame 5 would be straight again, like frame 0)
    assert s.current == 3 and bytes(s.image.value) != first_pose and bytes(s.timeline.value) != first_line
    assert s.label.value == "t =  0.10 s"
    assert (s.audio is not None) == with_audio
    assert "application/vnd.jupyter.widget-view+json" in s._repr_mimebundle_()


def test_side_by_side_panels_and_labels(tmp_path):
    from m3g_lite.render import render_side_by_side, save_animation

    a = Motion(np.zeros((6, 55, 3)), np.zeros((6, 100)), np.zeros((6, 3)))
    b = Motion(np.zeros((8, 55, 3)), np.zeros((8, 100)), np.zeros((8, 3)))
    b.poses[:, 17, 2] = -1.2  # right arm raised in the second clip only
    frames = render_side_by_side([a, b], labels=["original", "recon"], size=(160, 128), backend="matplotlib")
    assert frames.shape == (6, 128, 320, 3)  # cut to the shorter clip, panels side by side
    assert not np.array_equal(frames[0, :, :160], frames[0, :, 160:])  # the poses differ
    out = save_animation([a, b], tmp_path / "pair.gif", size=(160, 128), backend="matplotlib", labels=["a", "b"])
    assert out.exists() and out.stat().st_size > 0


def test_mp4_frames_are_streamed_and_the_bytes_are_those_of_the_whole_array(tmp_path):
    """save_animation sends an MP4's frames to the encoder one by one (memory does not grow with the
    clip); the file is byte for byte what encoding the array of all frames gives."""
    import numpy as np

    from m3g_lite import render as R
    from m3g_lite.motion import Motion

    m = Motion.rest(20)
    m.poses[:, 19, 2] = np.linspace(0, 1.0, 20)  # bend the right elbow
    kw = dict(size=(96, 96), backend="matplotlib")
    streamed = R.save_animation(m, tmp_path / "s.mp4", every=2, **kw)
    frames = R.render_frames(m, every=2, **kw)
    video.encode_mp4(frames, tmp_path / "a.mp4", m.fps / 2)
    assert streamed.read_bytes() == (tmp_path / "a.mp4").read_bytes()
    seen = []
    real = R._render_iter

    def spy(*a, **k):
        for f in real(*a, **k):
            seen.append(f.nbytes)
            yield f
    R._render_iter = spy
    try:
        R.save_animation(m, tmp_path / "t.mp4", **kw)
    finally:
        R._render_iter = real
    assert len(seen) == 20  # every frame came through the frame-by-frame generator
