"""The course in a real JupyterLab, driven in a real browser: the path a student takes with ``make lab``.

JupyterLab starts as ``make lab`` starts it (the course kernel, no browser of its own, a token, a free
port), on copies of notebooks 01 and 04 with their outputs cleared. Playwright drives Debian's headless
Chromium (``/usr/bin/chromium``: no browser is downloaded), runs every cell from the Run menu, and checks
that no cell printed an error, that the widgets are on the page, that moving the frame scrubber's slider
(01) or choosing another clip in the tokenizer explorer (04) changes what the widget shows (its pixels,
before and after), that notebook 01's live 3D view (pyvista's trame backend, which the setup call picks in
a person's JupyterLab) appears and turns when dragged, and that the kernel is still alive at the end. The screenshots are kept in
``.cache/lab/`` for a person to look at.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import netns  # tests/netns.py

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
JUPYTER = ROOT / ".venv" / "bin" / "jupyter"
TOKEN = "m3g-lite-test"
pytestmark = [
    pytest.mark.slow,  # a JupyterLab server and a browser: 40-120 s a test
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)"),
    pytest.mark.skipif(not JUPYTER.exists(), reason="the course's .venv (make setup) is not there"),
]
# Offline and headless, as root in a container: the flags Debian's Chromium needs to start there.
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run", "--disable-extensions",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--mute-audio"]
SHOTS = ROOT / ".cache" / "lab"
# set by test_notebook_01_runs_in_jupyterlab_with_the_network_unreachable for the run it starts in a
# namespace without network (tests/netns.py): that run checks first that the network is unreachable
OFFLINE = os.environ.get("M3G_LAB_OFFLINE") == "1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _api(base: str, path: str):
    with urllib.request.urlopen(f"{base}{path}?token={TOKEN}", timeout=10) as r:
        return json.loads(r.read())


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A JupyterLab server on copies of the notebooks (outputs cleared), its base URL; stopped at the end."""
    tmp = tmp_path_factory.mktemp("lab")
    (tmp / "notebooks").mkdir()
    for d in ("data_samples", "checkpoints", "results"):  # the notebooks read ../data_samples etc.
        (tmp / d).symlink_to(ROOT / d)
    for name in ("01_motion_as_data.ipynb", "04_multi_granular_tokens.ipynb"):
        nb = json.loads((ROOT / "notebooks" / name).read_text())
        for cell in nb["cells"]:
            if cell["cell_type"] == "code":
                cell["outputs"], cell["execution_count"] = [], None
        (tmp / "notebooks" / name).write_text(json.dumps(nb))
    port = _free_port()
    # As `make lab` starts it: the kernel's own inline matplotlib, a person's settings (not CI's), so the
    # setup call picks the live 3D backend (m3g_lite.runtime); VTK renders offscreen through EGL.
    env = {k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "CI", "PYVISTA_JUPYTER_BACKEND")}
    env["PYVISTA_OFF_SCREEN"] = "false"
    env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    log = open(tmp / "lab.log", "w")
    server = subprocess.Popen([str(JUPYTER), "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
                               f"--ServerApp.token={TOKEN}", f"--ServerApp.root_dir={tmp / 'notebooks'}",
                               "--MappingKernelManager.default_kernel_name=m3g_lite", "--allow-root",
                               # a layout of its own: never the tabs a person (or an earlier run) left open
                               f"--LabApp.workspaces_dir={tmp / 'workspaces'}",
                               f"--LabApp.user_settings_dir={tmp / 'settings'}"],
                              stdout=log, stderr=subprocess.STDOUT, env=env)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):
            try:
                _api(base, "/api/status")
                break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"jupyter lab exited: {(tmp / 'lab.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail("jupyter lab did not answer within 120 s")
        yield base
    finally:
        server.terminate()
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


def _pixels(locator) -> np.ndarray:
    from io import BytesIO

    from PIL import Image

    return np.asarray(Image.open(BytesIO(locator.screenshot())).convert("RGB"), dtype=np.int16)


def _run_all(browser, base: str, name: str):
    """Open ``name`` in JupyterLab, run every cell from the Run menu, wait until each has its number."""
    page = browser.new_page(viewport={"width": 1300, "height": 1000})
    page.goto(f"{base}/lab/workspaces/{Path(name).stem[:2]}/tree/{name}?reset&token={TOKEN}")  # this tab alone
    page.wait_for_selector(".jp-Notebook .jp-CodeCell", timeout=120_000)
    page.wait_for_function("() => document.querySelector('.jp-StatusBar-TextItem') !== null", timeout=60_000)
    dialog = page.locator(".jp-Dialog")  # "Select Kernel" may ask, preselecting the notebook's own kernel
    try:
        dialog.wait_for(state="visible", timeout=8_000)
    except Exception:  # playwright's TimeoutError: no dialog this time
        pass
    else:
        assert "m3g_lite" in dialog.locator("select").input_value() + dialog.text_content()
        dialog.locator("button.jp-mod-accept").click()
    page.wait_for_function("() => /Idle/.test(document.body.innerText)", timeout=120_000)  # the kernel is up
    news = page.locator(".jp-toast-button", has_text="No")  # "notified about official Jupyter news?": no
    if news.count():
        news.first.click()
    page.get_by_text("Run", exact=True).first.click()
    page.get_by_text("Run All Cells", exact=True).click()
    page.wait_for_function(  # every code cell numbered: none waiting ([ ]) or running ([*])
        """() => { const p = [...document.querySelectorAll('.jp-CodeCell .jp-InputPrompt')].map(e => e.textContent);
                   return p.length > 0 && p.every(t => /\\[\\d+\\]/.test(t)); }""", timeout=900_000)
    errors = page.locator(".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr'], "
                          ".jp-OutputArea-output .jp-RenderedText[data-mime-type='application/vnd.jupyter.error']")
    tracebacks = [t for t in errors.all_text_contents() if "Traceback" in t or "Error" in t]
    assert not tracebacks, f"{name}: a cell failed in JupyterLab:\n" + "\n".join(t[-1500:] for t in tracebacks)
    return page


def _kernel_alive(base: str):
    kernels = _api(base, "/api/kernels")
    assert kernels and all(k["execution_state"] in ("idle", "busy") for k in kernels), kernels


def _shot(page, name: str):
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / (f"offline_{name}" if OFFLINE else name)))


@pytest.mark.skipif(OFFLINE, reason="this is the run it starts")
@pytest.mark.skipif(not netns.can_go_offline(), reason="a network namespace needs root, unshare and ip")
def test_notebook_01_runs_in_jupyterlab_with_the_network_unreachable():
    """Notebook 01 as a student runs it offline: JupyterLab, the kernel, the live 3D view's trame server
    and the browser in a network namespace that holds only loopback. The test above runs there whole (every
    cell without an error, the scrubber moves, the live view draws and turns when dragged), so nothing on
    that path needs the network (trame-vtklocal's download is switched off: runtime._offline_trame)."""
    import sys

    test = f"{Path(__file__).resolve()}::test_notebook_01_frame_scrubber_moves_in_jupyterlab"
    done = subprocess.run([*netns.OFFLINE, sys.executable, "-m", "pytest", test, "-q", "-p", "no:cacheprovider"],
                          capture_output=True, text=True, timeout=1200, cwd=ROOT,
                          env={**os.environ, "M3G_LAB_OFFLINE": "1"})
    assert done.returncode == 0 and "1 passed" in done.stdout, done.stdout[-3000:] + done.stderr[-2000:]


def test_notebook_01_frame_scrubber_moves_in_jupyterlab(lab, browser):
    if OFFLINE:
        assert not netns.online(), "asked to run offline, but the network answers"
    page = _run_all(browser, lab, "01_motion_as_data.ipynb")
    scrubber = page.locator(".widget-vbox").filter(has=page.locator(".widget-slider")).first
    scrubber.scroll_into_view_if_needed()
    image = scrubber.locator(".widget-image").first
    page.wait_for_function("el => el.naturalWidth > 0", arg=image.element_handle(), timeout=30_000)
    before, label_before = _pixels(image), scrubber.locator(".widget-label").last.text_content()
    _shot(page, "01_scrubber_before.png")
    handle = scrubber.locator(".widget-slider .noUi-handle").first.bounding_box()
    track = scrubber.locator(".widget-slider .noUi-target").first.bounding_box()
    y = handle["y"] + handle["height"] / 2
    page.mouse.move(handle["x"] + handle["width"] / 2, y)  # drag the handle to 60 % of the track, as a student does
    page.mouse.down()
    page.mouse.move(track["x"] + 0.6 * track["width"], y, steps=12)
    page.mouse.up()
    page.wait_for_function("([el, old]) => el.textContent !== old",
                           arg=[scrubber.locator(".widget-label").last.element_handle(), label_before], timeout=30_000)
    page.wait_for_timeout(1500)  # the kernel renders the new frame and sends it back
    after = _pixels(image)
    _shot(page, "01_scrubber_after.png")
    assert before.shape == after.shape and np.abs(before - after).mean() > 0.5, "the skeleton image did not change"
    _turn_the_3d_view(page)
    _kernel_alive(lab)
    page.close()


def _turn_the_3d_view(page):
    """Section 9's live view (pyvista's trame backend, in an iframe): it appears, and a drag turns it."""
    frame = page.locator(".jp-OutputArea-output iframe").last
    frame.scroll_into_view_if_needed()
    frame.wait_for(state="visible", timeout=60_000)
    page.wait_for_timeout(4000)  # the trame page loads and draws its first image
    before = _pixels(frame)
    _shot(page, "01_view3d_before.png")
    assert before.std() > 5, "the 3D view is blank"
    box = frame.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 0.3 * box["width"], y, steps=15)  # orbit by a third of the view's width
    page.mouse.up()
    page.wait_for_timeout(3000)
    after = _pixels(frame)
    _shot(page, "01_view3d_after.png")
    assert before.shape == after.shape and np.abs(before - after).mean() > 0.5, "dragging did not turn the view"


def test_notebook_04_tokenizer_explorer_responds_in_jupyterlab(lab, browser):
    page = _run_all(browser, lab, "04_multi_granular_tokens.ipynb")
    explorer = page.locator(".widget-vbox").filter(has=page.locator(".widget-dropdown")).last
    explorer.scroll_into_view_if_needed()
    output = explorer.locator(".widget-output").first
    page.wait_for_function("el => el.querySelectorAll('img').length >= 2", arg=output.element_handle(),
                           timeout=60_000)
    before = _pixels(output)
    _shot(page, "04_explorer_before.png")
    decode = explorer.locator(".widget-dropdown select").nth(2)
    shown = decode.evaluate("s => s.options[s.selectedIndex] ? s.options[s.selectedIndex].text : ''")
    assert shown.replace("\xa0", " ") == "all granularities (sum)"  # on screen, not an empty box (ipywidgets
    # writes the spaces of an option as no-break spaces)
    clip = explorer.locator(".widget-dropdown select").nth(1)  # tokenizer, clip, decode
    options = clip.locator("option").all_text_contents()
    assert len(options) >= 2, options
    clip.select_option(label=options[1])
    page.wait_for_timeout(500)
    page.wait_for_function("el => el.querySelectorAll('img').length >= 2", arg=output.element_handle(),
                           timeout=60_000)
    page.wait_for_timeout(1500)
    after = _pixels(output)
    _shot(page, "04_explorer_after.png")
    same = before.shape == after.shape and np.abs(before - after).mean() < 0.5
    assert not same, "choosing another clip did not change the explorer"
    _kernel_alive(lab)
    page.close()
