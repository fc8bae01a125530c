"""The viewer draws what ``part.select`` left out (eyes, teeth, the back of the head) as
``render`` does, and shades the folds per fragment with the same fold map."""

import copy
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("moderngl")
pytest.importorskip("moderngl_window")

from test_export_carried import SCENE, mask_obj  # noqa: E402  (the same small head)
from test_viewer import x_display  # noqa: E402,F401  (a display for the real window)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from skinwrinkles.scene import load_scene
    d = tmp_path_factory.mktemp("carried")
    mask_obj(d / "mask.obj")
    (d / "mask.toml").write_text(SCENE)
    return load_scene(d / "mask.toml")


def _sclera_pixels(img) -> int:
    """Pixels of the sclera's pale grey (r, g, b close together and bright), not skin."""
    im = img.astype(int)
    return int(((im.min(axis=-1) > 110) & (im.max(axis=-1) - im.min(axis=-1) < 30)).sum())


def test_viewer_draws_the_carried_parts_as_render_does(scene):
    from skinwrinkles.session.rendering import render_scene
    from skinwrinkles.viewer.model import ViewerModel
    from skinwrinkles.viewer.window import HeadlessViewer
    m = ViewerModel(scene, texture_size=64, background=False)
    c = m.carried_mesh
    assert c is not None and len(c.F) == 2 + 320 + 80
    with HeadlessViewer(m, 128, ui=False) as hv:
        img = hv.render()
        app = hv.app
        # eyeball and strip drawn, the shell left out (as carried_layout says)
        assert app.renderer.n_triangles == len(m.F) + 2 + 320
        assert _sclera_pixels(img) > 40, "the eyeball shows, not covered by its shell"
        # the same picture as `render` of the same runtime (same layout, colours, folds)
        ref = render_scene(m.scene, frames=1, size=128, model=m).images[0]
        if os.environ.get("SKINWRINKLES_TEST_IMAGES"):     # to look at
            from skinwrinkles.io.output import save_png8
            save_png8(Path(os.environ["SKINWRINKLES_TEST_IMAGES"]) / "viewer_carried.png",
                      np.concatenate([img, ref], axis=1))
        diff = np.abs(img.astype(int) - ref.astype(int))
        assert diff.mean() < 1.0 and np.percentile(diff, 99) <= 8, (diff.mean(), diff.max())
        assert app.renderer.fold_tex is not None     # per-fragment fold shading is on
        cam = copy.deepcopy(app.camera)
    m.close()
    # without the carried parts the eyeball and the strip are gone
    bare = ViewerModel(scene, texture_size=64, background=False)
    bare.session.__dict__["carried_mesh"] = None
    with HeadlessViewer(bare, 128, ui=False) as hv:
        hv.app.camera = cam                          # the same view (it framed the parts too)
        alone = hv.render()
    bare.close()
    assert _sclera_pixels(alone) < _sclera_pixels(img) / 4
    bg = alone[0, 0].astype(int)
    covered = lambda im: int((np.abs(im.astype(int) - bg).sum(axis=-1) > 30).sum())  # noqa
    assert covered(img) > covered(alone) + 100


def test_viewer_poses_the_carried_parts_each_frame(scene):
    """The carried vertices are the model's carried_at(t) of the frame's time."""
    from skinwrinkles.viewer.model import ViewerModel
    from skinwrinkles.viewer.window import HeadlessViewer
    m = ViewerModel(scene, texture_size=64, background=False)
    rest = m.carried_mesh.V
    m.session.carried_at = lambda t: rest + np.array([0.0, -6.0 * t, 0.0])   # the eye drops
    with HeadlessViewer(m, 96, ui=False) as hv:
        a = hv.render()
        m.time = 1.0                                 # a still scene: set the clock directly
        b = hv.render()
        m.time = 0.0
        again = hv.render()
    m.close()
    assert np.array_equal(a, again)
    changed = np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > 30
    assert changed.sum() > 30                        # the eyeball moved
    assert not changed[:, :20].any()                 # the skin on the left did not


def test_fold_map_follows_edits_in_the_background(scene):
    """After a wrinkle edit the old curves' slopes are dropped at once; the new map is
    built off the frame loop and swapped in; then the frame is `render`'s again."""
    from skinwrinkles.session.rendering import render_scene
    from skinwrinkles.viewer.model import ViewerModel
    from skinwrinkles.viewer.window import HeadlessViewer
    from skinwrinkles.wrinkles.large_scale import fold_map
    m = ViewerModel(scene, texture_size=64, background=True)
    with HeadlessViewer(m, 96, ui=False) as hv:
        hv.render()
        g0, v0 = m.fold_map(), m.versions["folds"]
        assert g0 is not None and hv.app.renderer.fold_tex is not None
        m.move_control_point(0, 1, [0.4, 0.35])
        assert m.fold_map() is None and m.versions["folds"] > v0   # stale: not shown
        hv.render()
        m.wait()
        g1 = m.fold_map()
        assert g1 is not None and not np.array_equal(g0, g1)
        np.testing.assert_array_equal(g1, fold_map(m.wrinkles)[0])
        img = hv.render()
        assert hv.app.renderer.fold_tex is not None
        ref = render_scene(m.scene, frames=1, size=96, model=m).images[0]
        assert np.abs(img.astype(int) - ref.astype(int)).mean() < 1.0
    m.close()


@pytest.mark.slow
def test_the_bundled_face_in_the_viewer_is_renders_picture():
    """The ICT head at its brow raise: the viewer shows the whole head (eyes, teeth, the
    back of the head moved by the shapes) as `render` draws it."""
    from skinwrinkles.scene import load_scene
    from skinwrinkles.session.rendering import render_scene
    from skinwrinkles.viewer.model import ViewerModel
    from skinwrinkles.viewer.window import HeadlessViewer
    m = ViewerModel(load_scene("face"), texture_size=128, background=False)
    assert m.animated and m.carried_mesh is not None
    t = 0.5 * m.duration
    moved = np.abs(m.carried_at(t) - m.carried_mesh.V).max()
    assert moved > 0.5                              # the carried parts follow the shapes (mm)
    with HeadlessViewer(m, 160, ui=False) as hv:
        m.scrub(t)
        img = hv.render()
        assert hv.app.renderer.fold_tex is not None
        ref = render_scene(m.scene, times=[t], size=160, model=m).images[0]
    m.close()
    diff = np.abs(img.astype(int) - ref.astype(int))
    assert diff.mean() < 1.0, diff.mean()
    # the back of the head and the neck are drawn: the head covers its whole outline
    bg = img[0, 0].astype(int)
    covered = (np.abs(img.astype(int) - bg).sum(axis=-1) > 30).mean()
    assert covered > 0.3, covered


_WINDOW = r"""
import sys
from moderngl_window.timers.clock import Timer
from skinwrinkles.scene import load_scene
from skinwrinkles.viewer.window import SkinViewerWindow, _make_window
from skinwrinkles.viewer.model import ViewerModel
m = ViewerModel(load_scene(sys.argv[1]), texture_size=64)
w = _make_window(False, (640, 480))
cfg = SkinViewerWindow(ctx=w.ctx, wnd=w, timer=Timer(), model=m, ui=False)
for k in range(4):
    w.use(); w.render(k / 24, 1 / 24); w.swap_buffers()
m.wait()
for k in range(2):
    w.use(); w.render(k / 24, 1 / 24); w.swap_buffers()
import subprocess
xwd = subprocess.run(["xwd", "-root", "-silent"], capture_output=True, check=True).stdout
subprocess.run(["convert", "xwd:-", sys.argv[2]], input=xwd, check=True)
print("folds", cfg.app.renderer.fold_tex is not None)
cfg.release(); w.destroy(); m.close()
print("window ok")
"""


def test_a_real_window_shows_the_carried_parts(scene, x_display, tmp_path):
    """The pyglet window under X (Xvfb): the screen shows the eyeball beside the skin."""
    import shutil
    import subprocess
    import sys

    from PIL import Image
    if not (shutil.which("xwd") and shutil.which("convert")):
        pytest.skip("no xwd/convert for a screenshot")
    shot = tmp_path / "window.png"
    env = dict(os.environ, DISPLAY=x_display)
    r = subprocess.run([sys.executable, "-c", _WINDOW, str(scene.path), str(shot)],
                       capture_output=True, text=True, timeout=180, env=env)
    assert r.returncode == 0 and "window ok" in r.stdout, r.stderr[-2000:]
    assert "folds True" in r.stdout
    win = np.asarray(Image.open(shot).convert("RGB"))[:480, :640]
    im = win.astype(int)
    skin = (im[..., 0] > im[..., 1] + 8) & (im[..., 1] > im[..., 2]) & (im[..., 0] > 60)
    assert skin.mean() > 0.05, skin.mean()
    assert _sclera_pixels(win) > 100
