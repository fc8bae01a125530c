"""The interactive viewer (moderngl-window with imgui-bundle) and its headless mode.

``skinwrinkles view SCENE`` opens a window on a scene: orbit (left drag), pan
(right drag) and zoom (wheel); play, pause and scrub the animation; sliders for
skin colour (Equation 6), bump strength, each large wrinkle's d, w and r, and
Equation 1's coefficients; a texture-space panel with the mapped mesh (shaded
by its 3D normals, with the fine-scale furrows and strokes along the two
interpolated direction fields, as in the paper's Figure 4), where a click adds
a direction vector, a drag turns or moves one, a right click removes one, and
Bezier control points are dragged;
large-scale edits apply at once, fine-scale edits re-carve in the background
(progress bar) and swap in when done; an fps counter; keys: space play/pause,
S screenshot, Ctrl+S save the edited scene, R reset the camera to the
scene's, F turn it to face the skin (along the patch's mean normal).

The 3D view is ``render``'s picture of the same runtime: what ``part.select``
left out (eyes, teeth, the back of the head) is drawn beside the body, posed each
frame (``ViewerModel.carried_at``), in the colours of
:func:`skinwrinkles.session.rendering.carried_layout`, and the large wrinkles are
shaded per fragment from :meth:`ViewerModel.fold_map` (``Renderer.set_folds``).

``skinwrinkles view SCENE --headless --frames N`` runs the same window class on
moderngl-window's headless window (EGL), so the drawing and the panels are
exercised without a display.

Three layers:

* :class:`~skinwrinkles.viewer.model.ViewerModel`: the scene, its computed
  stages and the edits (no OpenGL);
* :class:`ViewerApp`: the renderer, the camera, the texture-space picture and
  the panels for one OpenGL context (window or headless);
* :class:`SkinViewerWindow`: the moderngl-window ``WindowConfig`` that feeds
  mouse and keys to imgui, the camera and the app.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

import moderngl_window as mglw

from skinwrinkles.io.output import save_png8
from skinwrinkles.session.rendering import carried_layout
from skinwrinkles.session.runtime import s_full_fine_of
from skinwrinkles.texture.uv import uv_and_wrap
from skinwrinkles.viewer.model import ViewerModel
from skinwrinkles.viewer.panels import TextureSpaceTool, draw_panels

__all__ = ["ViewerApp", "SkinViewerWindow", "HeadlessViewer", "run_window", "ViewerModel"]

_TS_VERT = """
#version 330
in vec2 in_uv;
in float in_shade;
uniform float u_offset;
out vec2 v_uv;
out float v_shade;
void main() {
    v_uv = in_uv;
    v_shade = in_shade;
    gl_Position = vec4((in_uv.x + u_offset) * 2.0 - 1.0, in_uv.y * 2.0 - 1.0, 0.0, 1.0);
}
"""

_TS_FRAG = """
#version 330
uniform sampler2D heights;
uniform int mode;
uniform vec4 colour;
in vec2 v_uv;
in float v_shade;
out vec4 f_colour;
void main() {
    if (mode == 1) { f_colour = colour; return; }
    vec2 h = texture(heights, vec2(fract(v_uv.x), v_uv.y)).rg;
    float hh = clamp(1.0 - ((1.0 - h.r) + (1.0 - h.g)), 0.0, 1.0);
    f_colour = vec4(vec3(v_shade * (0.35 + 0.65 * hh)), 1.0);
}
"""


class TextureSpacePicture:
    """The mapped mesh drawn into a texture: Lambert-shaded by its 3D normals, the
    fine-scale furrows multiplied in, the wireframe on top (Figure 4's look)."""

    def __init__(self, ctx, size: int = 512) -> None:
        import moderngl
        self.ctx, self.size, self._mgl = ctx, int(size), moderngl
        self.prog = ctx.program(vertex_shader=_TS_VERT, fragment_shader=_TS_FRAG)
        self.texture = ctx.texture((self.size, self.size), 4)
        self.fbo = ctx.framebuffer(color_attachments=[self.texture])
        self._heights = None
        self._vao_tri = self._vao_lines = self._vao_strokes = None
        self._stroke_buf = None
        self._n_fields = 0
        self._buffers: list = []
        self.key: tuple | None = None

    def set_mesh(self, V, F, uv, wrap_u: bool | None = None, wire_F=None, wire_uv=None) -> None:
        """The mesh to shade (V, F, uv) and the one to draw as wireframe (default the same;
        the viewer passes the unrefined body mesh, the paper's mapped mesh). ``uv`` may be
        a TextureSpace, which brings ``wrap_u``."""
        from skinwrinkles.mesh.geometry import vertex_normals
        from skinwrinkles.viewer.geometry import unique_edges
        uv, wrap_u = uv_and_wrap(uv, wrap_u)
        for b in self._buffers:
            b.release()
        self._buffers = []
        N = vertex_normals(np.asarray(V, float), np.asarray(F, np.int64))
        # light from the mean normal's side, so the patch faces the light
        L = N.mean(axis=0)
        L = L / (np.linalg.norm(L) or 1.0)
        shade = np.clip(0.25 + 0.75 * (N @ L), 0.0, 1.0)
        corners = _corner_uv(uv, F, wrap_u)                      # (m, 3, 2)
        tri = np.concatenate([corners.reshape(-1, 2),
                              shade[np.asarray(F).reshape(-1)][:, None]], axis=1)
        wF = np.asarray(F if wire_F is None else wire_F, dtype=np.int64)
        wuv = np.asarray(uv if wire_uv is None else wire_uv, dtype=np.float64)
        if wrap_u:  # edges from the unwrapped corners (seam edges not stretched)
            c = _corner_uv(wuv, wF, True)
            lines = np.concatenate([c[:, [0, 1]], c[:, [1, 2]], c[:, [2, 0]]]).reshape(-1, 2)
        else:
            lines = wuv[unique_edges(wF).reshape(-1)]
        if len(lines) == 0:
            lines = np.zeros((2, 2))  # GL buffers cannot be empty
        lines = np.concatenate([lines, np.zeros((len(lines), 1))], axis=1)
        b1 = self.ctx.buffer(tri.astype("f4").tobytes())
        b2 = self.ctx.buffer(lines.astype("f4").tobytes())
        self._buffers = [b1, b2]
        self._vao_tri = self.ctx.vertex_array(self.prog, [(b1, "2f 1f", "in_uv", "in_shade")])
        self._vao_lines = self.ctx.vertex_array(self.prog, [(b2, "2f 1f", "in_uv", "in_shade")])
        self._wrap = bool(wrap_u)

    def set_fields(self, uv, fields, max_strokes: int = 600) -> None:
        """Short strokes along each interpolated direction field (Figure 4b), at up to
        ``max_strokes`` vertices, half-length proportional to the magnitude m."""
        uv = np.asarray(uv, dtype=np.float64)
        step = max(1, len(uv) // max_strokes)
        ids = np.arange(0, len(uv), step)
        segs = []
        for k, f in enumerate(fields):
            f = np.asarray(f, dtype=np.float64)[ids]
            h = 0.012 * f  # half a stroke: 1.2 % of the square at m = 1
            seg = np.stack([uv[ids] - h, uv[ids] + h], axis=1).reshape(-1, 2)
            segs.append(np.concatenate([seg, np.full((len(seg), 1), float(k))], axis=1))
        data = np.concatenate(segs) if segs else np.zeros((2, 3))
        if self._stroke_buf is not None:
            self._stroke_buf.release()
        self._stroke_buf = self.ctx.buffer(data.astype("f4").tobytes())
        self._vao_strokes = self.ctx.vertex_array(
            self.prog, [(self._stroke_buf, "2f 1f", "in_uv", "in_shade")])
        self._n_fields = len(fields)

    def set_heights(self, h1, h2) -> None:
        k = max(1, h1.shape[0] // (2 * self.size))  # the picture needs no more than 2x its size
        data = np.ascontiguousarray(np.stack([h1[::k, ::k], h2[::k, ::k]], axis=-1)[::-1]
                                    .astype("f4"))
        h1 = h1[::k, ::k]
        if self._heights is not None:
            self._heights.release()
        self._heights = self.ctx.texture((h1.shape[1], h1.shape[0]), 2, data.tobytes(), dtype="f4")
        self._heights.repeat_x = True

    def draw(self) -> None:
        mgl = self._mgl
        self.fbo.use()
        self.ctx.viewport = (0, 0, self.size, self.size)
        self.fbo.clear(0.12, 0.12, 0.14, 1.0)
        self.ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE)
        self.ctx.enable(mgl.BLEND)
        self.ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        if self._heights is not None:
            self._heights.use(location=0)
        self.prog["heights"].value = 0
        offsets = (0.0, -1.0) if self._wrap else (0.0,)
        for off in offsets:
            self.prog["u_offset"].value = off
            self.prog["mode"].value = 0
            self._vao_tri.render(mgl.TRIANGLES)
            self.prog["mode"].value = 1
            self.prog["colour"].value = (0.05, 0.05, 0.08, 0.45)
            self._vao_lines.render(mgl.LINES)
            if self._vao_strokes is not None:  # field k's strokes in its arrow colour
                from skinwrinkles.viewer.panels import FIELD_COLOURS
                for k in range(self._n_fields):
                    r, g, b = FIELD_COLOURS[k % len(FIELD_COLOURS)]
                    self.prog["colour"].value = (r, g, b, 0.8)
                    # strokes are 2 vertices each, field after field
                    n = (self._stroke_buf.size // 12) // max(self._n_fields, 1)
                    self._vao_strokes.render(mgl.LINES, vertices=n, first=k * n)
        self.ctx.disable(mgl.BLEND)

    def release(self) -> None:
        for b in self._buffers + [self._heights, self._stroke_buf, self.fbo, self.texture,
                                  self.prog]:
            if b is not None:
                b.release()


def _corner_uv(uv, F, wrap_u: bool) -> np.ndarray:
    """Per-triangle corner UVs, seam triangles unwrapped (texture_space.corner_uv)."""
    try:
        from skinwrinkles.texture.space import corner_uv
        return np.asarray(corner_uv(uv, F, wrap_u), dtype=np.float64)
    except ImportError:
        return np.asarray(uv, dtype=np.float64)[np.asarray(F)]


class ViewerApp:
    """Everything the viewer draws in one OpenGL context, and its panels.

    Parameters
    ----------
    model : ViewerModel
    ctx : moderngl.Context
        The window's context (or the headless window's).
    window_size : (int, int)
    ui : bool
        Draw the imgui panels (needs an imgui renderer set by the window).
    """

    def __init__(self, model: ViewerModel, ctx, window_size: tuple[int, int], ui: bool = True) -> None:
        from skinwrinkles.render.camera import OrbitCamera
        from skinwrinkles.render.renderer import Renderer
        self.model = model
        self.ctx = ctx
        self.window_size = tuple(int(x) for x in window_size)
        self.ui = ui
        self.renderer = Renderer(ctx, size=max(16, min(self.window_size)))
        self.camera = OrbitCamera.from_params(model.scene.render, _framed(model))
        self.tool = TextureSpaceTool(model)
        self.picture = TextureSpacePicture(ctx, 512) if ui else None
        self.imgui_renderer = None
        self.save_path = f"{model.scene.name}_edited.toml"
        self.status = ""
        self.screenshot_requested = False
        self.screenshot_dir = Path("screenshots")
        self.scene_image: np.ndarray | None = None
        self.capture = False
        self.expand_all = False  # open every panel (the headless run exercises them all)
        self._seen: dict[str, Any] = {}
        self._times: deque = deque(maxlen=60)
        self.fps = 0.0
        self.frame_seconds = 0.0
        self._last = None

    # ------------------------------------------------------------ uploads
    def sync(self) -> None:
        """Swap in finished re-carves and upload what changed since the last frame."""
        m, r, seen = self.model, self.renderer, self._seen
        m.poll()
        if seen.get("mesh") != m.versions["mesh"]:
            # what part.select left out (eyes, teeth, the back of the head) beside the body,
            # unwrinkled, in the colours of `render` (session.rendering.carried_layout)
            self._carried = carried = m.carried_mesh
            if carried is None:
                r.set_mesh(m.F, m.rest_space)
            else:
                cF, cUV = carried_layout(carried)
                sp = m.rest_space
                r.set_mesh(np.r_[m.F, cF + len(m.V_rest)], sp.with_UV(np.r_[sp.uv, cUV]))
            seen["mesh"] = m.versions["mesh"]
            seen.pop("frame", None)
            seen.pop("folds", None)      # the fold map wraps as the mesh's texture space
            if self.picture is not None:
                self.picture.set_mesh(m.V_rest, m.F, m.rest_space,
                                      wire_F=m.body.F, wire_uv=m.uv0)
                seen.pop("picture", None)
        if seen.get("heights") != m.versions["heights"]:
            h = m.heights
            r.set_heights(h[0], h[1] if len(h) > 1 else None,
                          r=float(getattr(m.scene.fine, "r_fine", 0.5)),
                          s_full=s_full_fine_of(m.scene, 2))
            seen["heights"] = m.versions["heights"]
            if self.picture is not None:
                self.picture.set_heights(h[0], h[1] if len(h) > 1 else np.ones_like(h[0]))
                self.picture.set_fields(m.uv0, m.fields)  # they change together
                seen.pop("picture", None)
        # the large wrinkles' slopes per fragment (as `render`), while the map is current
        grad = m.fold_map()
        if seen.get("folds") != m.versions["folds"]:
            r.set_folds(grad)
            seen["folds"] = m.versions["folds"]
            seen.pop("frame", None)      # update() reads whether the map is there
        key = (m.time, m.versions["geometry"], m.folds_per_pixel())
        if seen.get("frame") != key:
            r.update(*self._frame_arrays(m.frame()))
            seen["frame"] = key

    def _frame_arrays(self, fr) -> tuple:
        """The renderer's (V, N, s_fine, fold) of a frame: the body's, then the carried
        parts' posed at the model's time (their normals at rest, no shrinkage or folds)."""
        n = len(fr.V)
        s = np.asarray(fr.s_fine, dtype=np.float64)
        s = s[:, None] if s.ndim == 1 else (s.T if s.shape[0] != n else s)   # (n, k)
        s = np.c_[s, np.zeros((n, 2))][:, :2]
        fold = getattr(fr, "fold", None)
        carried = getattr(self, "_carried", None)
        if carried is None:
            return fr.V, fr.N, s, fold
        k = len(carried.V)
        V = np.r_[np.asarray(fr.V, dtype=np.float64), self.model.carried_at(self.model.time)]
        N = None if fr.N is None else np.r_[fr.N, carried.N]
        if fold is not None:
            fold = (np.r_[fold[0], carried.N], np.r_[fold[1], np.zeros(k)])
        return V, N, np.r_[s, np.zeros((k, 2))], fold

    def texture_space_texture(self):
        """The texture-space picture (redrawn only when the mesh or heights changed).

        Returns
        -------
        moderngl.Texture or None
            None when the window has no panels (``ui=False``).
        """
        if self.picture is None:
            return None
        if "picture" not in self._seen:
            self.picture.draw()
            self._seen["picture"] = True
            if self.imgui_renderer is not None and self.picture.texture.glo not in getattr(
                    self.imgui_renderer, "_textures", {}):
                self.imgui_renderer.register_texture(self.picture.texture)
        return self.picture.texture

    # ------------------------------------------------------------ drawing
    def render(self, dt: float, framebuffer) -> None:
        """One frame: advance the clock, upload, draw the skin, then the panels.

        Parameters
        ----------
        dt : float
            Seconds since the last frame.
        framebuffer : moderngl.Framebuffer
            Where to draw (the window's).
        """
        t0 = time.perf_counter()
        self.model.step(dt)
        self.sync()
        if min(framebuffer.size) <= 0:  # a minimised or not yet mapped window
            return
        # the texture-space picture is drawn into its own framebuffer before the frame
        if self.ui:
            self.texture_space_texture()
        self.renderer.draw(self.model.scene.render, self.camera, self.model.scene.skin,
                           framebuffer=framebuffer)
        if self.capture or self.screenshot_requested:
            self.scene_image = read_framebuffer(framebuffer)
        if self.screenshot_requested:
            self.screenshot_requested = False
            self.screenshot(self.scene_image)
        if self.ui and self.imgui_renderer is not None:
            from imgui_bundle import imgui
            imgui.get_io().delta_time = max(dt, 1e-4)
            imgui.new_frame()
            draw_panels(self)
            imgui.render()
            framebuffer.use()
            self.imgui_renderer.render(imgui.get_draw_data())
        now = time.perf_counter()
        self.frame_seconds = now - t0
        if self._last is not None:
            self._times.append(now - self._last)
        self._last = now
        if self._times:
            self.fps = len(self._times) / max(sum(self._times), 1e-9)

    def screenshot(self, image: np.ndarray | None = None) -> Path:
        """Save the last frame's skin image as PNG in :attr:`screenshot_dir`.

        Parameters
        ----------
        image : (h, w, 3) uint8 ndarray, optional
            The image to save (default the last frame's).

        Returns
        -------
        Path
            The file written.
        """
        image = self.scene_image if image is None else image
        self.screenshot_dir.mkdir(parents=True, exist_ok=True)
        k = len(list(self.screenshot_dir.glob(f"{self.model.scene.name}_*.png")))
        path = self.screenshot_dir / f"{self.model.scene.name}_{k:04d}.png"
        save_png8(path, image)
        self.status = f"screenshot: {path}"
        return path

    def save(self, path: str | Path | None = None) -> Path | None:
        """Save the edited scene (to :attr:`save_path` unless given); the status says where.

        Parameters
        ----------
        path : path-like, optional
            The ``.toml`` to write.

        Returns
        -------
        Path or None
            The file written, or None when it could not be saved.
        """
        from skinwrinkles.core.errors import SkinwrinklesError
        try:
            out = self.model.save_scene(path or self.save_path)
        except (SkinwrinklesError, OSError) as e:
            self.status = f"not saved: {e}"
            return None
        self.status = f"saved {out}"
        return out

    def reset_camera(self) -> None:
        """Back to the scene's ``[render]`` camera."""
        from skinwrinkles.render.camera import OrbitCamera
        self.camera = OrbitCamera.from_params(self.model.scene.render, _framed(self.model))

    def face_the_skin(self) -> None:
        """Turn the camera to look at the patch along its mean normal (the skin's outside)."""
        from skinwrinkles.mesh.geometry import vertex_normals
        V = self.model.V_rest
        n = vertex_normals(V, self.model.F).mean(axis=0)
        if np.linalg.norm(n) < 1e-9:
            return
        n = n / np.linalg.norm(n)
        self.camera.azimuth = float(np.degrees(np.arctan2(n[0], n[2])))
        self.camera.elevation = float(np.clip(np.degrees(np.arcsin(n[1])), -89.0, 89.0))

    def release(self) -> None:
        """Free the GL objects (renderer, textures)."""
        self.renderer.release()
        if self.picture is not None:
            self.picture.release()


def _framed(model) -> np.ndarray:
    """The points the scene's camera frames: the body and the parts carried beside it
    (as `render` frames them)."""
    carried = model.carried_mesh
    return model.V_rest if carried is None else np.r_[model.V_rest, carried.V]


def read_framebuffer(fbo) -> np.ndarray:
    """(h, w, 3) uint8 image of a framebuffer, row 0 at the top."""
    w, h = fbo.size
    raw = fbo.read(components=3, alignment=1)
    return np.ascontiguousarray(np.frombuffer(raw, np.uint8).reshape(h, w, 3)[::-1])


class SkinViewerWindow(mglw.WindowConfig):
    """The viewer's moderngl-window ``WindowConfig`` (the window or the headless one).

    See :func:`run_window` and :class:`HeadlessViewer`.

    Parameters
    ----------
    model : ViewerModel, optional
        The scene's runtime to show and edit.
    ui : bool
        Draw the imgui panels.
    **kwargs
        Passed to ``moderngl_window.WindowConfig``.
    """

    title = "skinwrinkles"
    gl_version = (3, 3)
    window_size = (1280, 800)
    aspect_ratio = None
    resizable = True
    vsync = True
    clear_color = None

    def __init__(self, model: ViewerModel | None = None, ui: bool = True, **kwargs) -> None:
        super().__init__(**kwargs)
        if model is None:
            raise ValueError("SkinViewerWindow needs model=ViewerModel(...)")
        self.app = ViewerApp(model, self.ctx, self.wnd.buffer_size, ui=ui)
        self._imgui_ctx = None
        if ui:
            from imgui_bundle import imgui
            from moderngl_window.integrations.imgui_bundle import ModernglWindowRenderer
            self._imgui_ctx = imgui.create_context()
            imgui.get_io().set_ini_filename("")  # no imgui.ini in the user's folder
            self.imgui = ModernglWindowRenderer(self.wnd)
            self.app.imgui_renderer = self.imgui
        else:
            self.imgui = None

    def on_render(self, time_: float, frametime: float) -> None:
        """moderngl-window's frame callback: one :meth:`ViewerApp.render`.

        Parameters
        ----------
        time_ : float
            Seconds since the window opened.
        frametime : float
            Seconds since the last frame.
        """
        self.app.window_size = tuple(self.wnd.size)
        self.app.render(frametime, self.wnd.fbo)

    def on_resize(self, width: int, height: int) -> None:
        """The window was resized.

        Parameters
        ----------
        width, height : int
            New size, pixels.
        """
        if self.imgui is not None:
            self.imgui.resize(width, height)

    def _ui_wants_mouse(self) -> bool:
        if self.imgui is None:
            return False
        from imgui_bundle import imgui
        return bool(imgui.get_io().want_capture_mouse)

    def on_mouse_position_event(self, x, y, dx, dy) -> None:
        """The mouse moved (no button held).

        Parameters
        ----------
        x, y : int
            Position, pixels.
        dx, dy : int
            Motion, pixels.
        """
        if self.imgui is not None:
            self.imgui.mouse_position_event(x, y, dx, dy)

    def on_mouse_drag_event(self, x, y, dx, dy) -> None:
        """The mouse moved with a button held: orbit the camera or drag in the texture-space tool.

        Parameters
        ----------
        x, y : int
            Position, pixels.
        dx, dy : int
            Motion, pixels.
        """
        if self.imgui is not None:
            self.imgui.mouse_drag_event(x, y, dx, dy)
        if self._ui_wants_mouse():
            return
        states = self.wnd.mouse_states
        if states.left:
            self.app.camera.orbit(-0.4 * dx, 0.4 * dy)
        elif states.right or states.middle:
            h = max(self.wnd.size[1], 1)
            self.app.camera.pan(-dx / h, dy / h)

    def on_mouse_scroll_event(self, x_offset, y_offset) -> None:
        """The wheel turned: zoom the camera.

        Parameters
        ----------
        x_offset, y_offset : float
            Wheel steps.
        """
        if self.imgui is not None:
            self.imgui.mouse_scroll_event(x_offset, y_offset)
        if not self._ui_wants_mouse():
            self.app.camera.zoom(0.9 ** float(y_offset))

    def on_mouse_press_event(self, x, y, button) -> None:
        """A mouse button went down.

        Parameters
        ----------
        x, y : int
            Position, pixels.
        button : int
            Which button (1 left, 2 right).
        """
        if self.imgui is not None:
            self.imgui.mouse_press_event(x, y, button)

    def on_mouse_release_event(self, x, y, button) -> None:
        """A mouse button went up.

        Parameters
        ----------
        x, y : int
            Position, pixels.
        button : int
            Which button (1 left, 2 right).
        """
        if self.imgui is not None:
            self.imgui.mouse_release_event(x, y, button)

    def on_unicode_char_entered(self, char) -> None:
        """A character was typed (for the imgui text fields).

        Parameters
        ----------
        char : str
            The character.
        """
        if self.imgui is not None:
            self.imgui.unicode_char_entered(char)

    def on_key_event(self, key, action, modifiers) -> None:
        """A key went down or up (shortcuts: play, save, screenshot).

        Parameters
        ----------
        key : int
            moderngl-window's key code.
        action : int
            Press or release.
        modifiers : KeyModifiers
            Shift, Ctrl, Alt held.
        """
        if self.imgui is not None:
            self.imgui.key_event(key, action, modifiers)
            from imgui_bundle import imgui
            if imgui.get_io().want_text_input:  # typing a file name: keys are text
                return
        keys = self.wnd.keys
        if action != keys.ACTION_PRESS:
            return
        if key == keys.SPACE:
            self.app.model.toggle_play()
        elif key == keys.S and getattr(modifiers, "ctrl", False):
            self.app.save()
        elif key == keys.S:
            self.app.screenshot_requested = True
        elif key == keys.R:
            self.app.reset_camera()
        elif key == keys.F:
            self.app.face_the_skin()

    def on_close(self) -> None:
        """The window is closing: free the GL objects."""
        self.app.model.close()

    def release(self) -> None:
        """Free GL objects and the imgui context (headless use)."""
        self.app.release()
        if self.imgui is not None:
            from imgui_bundle import imgui
            self.imgui.shutdown()
            imgui.destroy_context(self._imgui_ctx)
            self.imgui = None


def _make_window(headless: bool, size: tuple[int, int]):
    if headless:
        from moderngl_window.context.headless import Window
        window = Window(title=SkinViewerWindow.title, size=size, gl_version=SkinViewerWindow.gl_version,
                        backend="egl", vsync=False, resizable=False)
    else:
        window_cls = mglw.get_local_window_cls(None)
        window = window_cls(title=SkinViewerWindow.title, size=size,
                            gl_version=SkinViewerWindow.gl_version, resizable=True, vsync=True)
    mglw.activate_context(window=window)
    return window


class HeadlessViewer:
    """The viewer's window class on moderngl-window's headless (EGL) window.

    Parameters
    ----------
    model : ViewerModel
    size : int
        Width and height of the (square) window in pixels.
    ui : bool
        Draw the panels too (on top of the skin image; :meth:`render` returns
        the skin image read before the panels are drawn).

    Examples
    --------
    >>> hv = HeadlessViewer(ViewerModel(load_scene("hand"), texture_size=128), 128)  # doctest: +SKIP
    >>> a = hv.render(); hv.model.set_skin(melanin=0.8); b = hv.render()            # doctest: +SKIP
    """

    def __init__(self, model: ViewerModel, size: int = 512, ui: bool = True) -> None:
        from moderngl_window.timers.clock import Timer
        self.model = model
        self.window = _make_window(True, (int(size), int(size)))
        self.config = SkinViewerWindow(ctx=self.window.ctx, wnd=self.window, timer=Timer(),
                                       model=model, ui=ui)
        self.app = self.config.app
        self.app.capture = True
        self.app.expand_all = True
        self.time = 0.0
        if ui:  # imgui lays auto-sized windows out on their first frame and shows them from the second
            self.render(0.0)

    def render(self, dt: float = 0.0) -> np.ndarray:
        """Run one frame, advancing the clock by ``dt``.

        Parameters
        ----------
        dt : float
            Seconds.

        Returns
        -------
        (h, w, 3) uint8 ndarray
            The skin image.
        """
        self.time += dt
        self.window.use()
        self.window.render(self.time, dt)
        self.window.ctx.finish()
        return self.app.scene_image

    def window_image(self) -> np.ndarray:
        """The whole window as last drawn, panels included.

        Returns
        -------
        (h, w, 3) uint8 ndarray
            RGB image, row 0 at the top.
        """
        return read_framebuffer(self.window.fbo)

    def close(self) -> None:
        """Close the offscreen window and free its GL objects."""
        self.model.close()
        self.config.release()
        self.window.destroy() if hasattr(self.window, "destroy") else None

    def __enter__(self) -> "HeadlessViewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_window(model: ViewerModel, size: tuple[int, int] = (1280, 800),
               save_path: str | None = None, face: bool = False) -> None:
    """Open the interactive window on ``model`` and run until it is closed.

    Parameters
    ----------
    model : ViewerModel
        The scene's runtime.
    size : (int, int)
        Window width and height, pixels.
    save_path : str, optional
        Where Ctrl+S and the save button write the edited scene
        (default ``<scene name>_edited.toml`` in the current folder).
    face : bool
        Turn the camera to face the skin.
    """
    from moderngl_window.timers.clock import Timer
    model.start_worker()  # a worker process (if chosen) starts while the window opens
    window = _make_window(False, size)
    config = SkinViewerWindow(ctx=window.ctx, wnd=window, timer=Timer(), model=model, ui=True)
    if save_path:
        config.app.save_path = str(save_path)
    if face:
        config.app.face_the_skin()
    window._config = __import__("weakref").ref(config)
    window.swap_buffers()
    window.set_default_viewport()
    mglw.run_window_config_instance(config)
