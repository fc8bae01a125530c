"""The viewer's state and edit logic, without any window or OpenGL.

:class:`ViewerModel` holds a scene and everything computed from it (the body
mesh, its texture space, the two direction fields, the fine-scale height
fields, the large-scale wrinkles and the animation) and offers one method per
kind of edit. The interactive window (:mod:`skinwrinkles.viewer.window`) and its
headless mode call these methods and then read the renderer's inputs from the
model; tests call them directly.

Edits are of two speeds, as in the paper:

* large-scale edits (a wrinkle's depth d, width w, modulation r or a control
  point; :meth:`WrinkleSet.update <skinwrinkles.wrinkles.large_scale.WrinkleSet.update>`
  recomputes only that wrinkle) and rendering edits (skin colour, bump
  strength) apply on the fly: the next frame shows them. In an animated scene
  the shrinkage operator of Equation 4 is then rebuilt in the background; until
  it is, the edited wrinkles are shown at M(0) = r;
* fine-scale edits (Equation 1's coefficients, the seed, a direction vector
  added or dragged) re-carve the height fields in the background (a thread,
  or a worker process: ``carver``); the old heights stay on screen,
  :attr:`ViewerModel.recarve_progress` tells how far the carving is, and
  :meth:`ViewerModel.poll` swaps the new heights in when done. Edits that
  arrive while a carving runs are coalesced into one more carving.

The scene is built by a :class:`~skinwrinkles.session.Session` (the one
runtime every command uses); the model is the editor on top of it. The mesh
drawn is the body refined once around the wrinkles the scene opened with
(Volino and Thalmann's refinement); per-vertex data (direction fields after a
re-carve, skin weights, shape deltas) is carried onto it by the refinement's
interpolation matrix ``session.P``;
moving a wrinkle later does not re-refine (the vertex ids, skin weights and
operators stay valid while editing): save and reopen to refine for the new
curves.

Every edit is validated by the same rules as the scene file (through
:func:`skinwrinkles.core.params.from_mapping`), so the scene saved by
:meth:`ViewerModel.save_scene` always loads back.
"""

from __future__ import annotations

import concurrent.futures
import copy
import dataclasses
import os
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from skinwrinkles.core.errors import SkinwrinklesError, UsageError
from skinwrinkles.core.params import from_mapping, to_mapping
from skinwrinkles.session import FrameInputs, Session, snapshot_wrinkles
from skinwrinkles.texture.uv import scene_uv, space_uv
from skinwrinkles.viewer.geometry import arrow_tip, clamp_uv
from skinwrinkles.viewer.worker import CarveWorker, carve_job

__all__ = ["ViewerModel", "FrameInputs", "parse_setting", "numeric_fields"]


def parse_setting(text: str) -> tuple[str, Any]:
    """Split ``key=value`` from the command line; the value is read as TOML.

    A value that is not valid TOML (``render.brdf=lafortune``) is taken as a string.

    Parameters
    ----------
    text : str
        ``key=value``.

    Returns
    -------
    key : str
        The dotted key.
    value : object
        The value.

    Examples
    --------
    >>> from skinwrinkles.viewer.model import parse_setting
    >>> parse_setting("skin.melanin=0.4")
    ('skin.melanin', 0.4)
    >>> parse_setting("render.brdf=lafortune")
    ('render.brdf', 'lafortune')
    """
    if "=" not in text:
        raise UsageError(f"'--set {text}' is not key=value", place="--set",
                         fix="write it as section.key=value, e.g. skin.melanin=0.4")
    key, raw = text.split("=", 1)
    key, raw = key.strip(), raw.strip()
    if not key:
        raise UsageError(f"'--set {text}' has no key", place="--set",
                         fix="write it as section.key=value, e.g. skin.melanin=0.4")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def numeric_fields(obj: Any) -> list[tuple[str, type, float, float, str]]:
    """The numeric fields of a params dataclass, with their slider ranges.

    The slider range is the field's declared range; an open end is replaced
    by a range around the current value (a slider needs two ends).

    Parameters
    ----------
    obj : dataclass instance
        Fields made with :func:`~skinwrinkles.core.params.param`.

    Returns
    -------
    list of (str, type, float, float, str)
        (name, int or float, lo, hi, doc) per numeric field.
    """
    import typing
    out = []
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        tp = hints.get(f.name)
        if tp not in (int, float):
            continue
        v = getattr(obj, f.name)
        lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
        span = max(abs(float(v)) * 4.0, 1.0)
        lo = float(lo) if lo is not None else min(float(v), 0.0) - (span if float(v) < 0 else 0.0)
        hi = float(hi) if hi is not None else float(v) + span
        if tp is int:  # keep int sliders usable (seed goes up to 2**32)
            hi = min(hi, max(lo + 1000.0, float(v) * 4 + 10))
        out.append((f.name, tp, lo, hi, f.metadata.get("doc", "")))
    return out


def _revalidate(obj: Any, changes: dict, where: str, file: str | None = None) -> Any:
    """``obj`` with ``changes`` applied, validated like the scene file (SceneError)."""
    table = to_mapping(obj)
    for k, v in changes.items():
        if v is None:  # None means "unset" (TOML has no null)
            table.pop(k, None)
        else:
            table[k] = to_mapping(v)
    return from_mapping(type(obj), table, where=where, file=file)


class ViewerModel:
    """A scene under edit: its computed stages, the animation clock and the edits.

    Parameters
    ----------
    scene : skinwrinkles.scene.Scene
        The scene to view; it is copied (the caller's is never changed).
    texture_size : int, optional
        Size of the fine-scale height fields the viewer carves (default: the
        scene's ``fine.size``); a viewer setting, not written to the scene.
    background : bool
        Re-carve in the background (True) or at once in the calling thread (False).
    carver : {"thread", "process"}
        Where background carvings run: a thread (the carving kernels release
        the GIL) or a worker process (:class:`~skinwrinkles.viewer.worker.CarveWorker`:
        nothing it does can hold up the window). Both give identical heights.

    Attributes
    ----------
    scene : Scene
        The edited scene (save it with :meth:`save_scene`).
    session : skinwrinkles.session.Session
        The runtime the scene was built by (it shares ``scene``); the model
        keeps the edited state (fields after a re-carve, the frame updater).
    notes : list of str
        What the viewer could not set up (a stage missing in this build, a
        scene without animation): shown in the window, printed headless.
    V_rest, F, UV : arrays
        The mesh drawn (after any refinement), (n,3), (m,3), (n,2).
    heights : list of (size, size) arrays
        The fine-scale height fields in use (1 = untouched skin).
    fields : list of (n0, 2) arrays
        The interpolated direction fields over the body mesh.
    time, playing, speed : float, bool, float
        The animation clock.
    versions : dict
        Counters ("mesh", "heights", "geometry", "look", "folds") bumped by each
        change, so the window uploads only what changed.
    """

    def __init__(self, scene, texture_size: int | None = None, background: bool = True,
                 carver: str = "thread") -> None:
        self.scene = copy.deepcopy(scene)
        self.file = str(scene.path) if getattr(scene, "path", None) else None
        self.texture_size = int(texture_size or self.scene.fine.size)
        self.background = background
        if carver not in ("process", "thread"):
            raise ValueError(f"carver must be 'process' or 'thread', got {carver!r}")
        self.carver = carver
        self._worker = None
        self._future_gen = 0
        self._future_t0 = 0.0
        self.notes: list[str] = []
        self.versions = {"mesh": 0, "heights": 0, "geometry": 0, "look": 0, "folds": 0}
        self.time = 0.0
        self.playing = False
        self.speed = 1.0
        self.timings: dict[str, float] = {}
        self._lock = threading.Lock()
        self._executor: concurrent.futures.ThreadPoolExecutor | None = None
        self._future: concurrent.futures.Future | None = None
        self._pending = False           # an edit arrived while carving
        self._generation = 0            # of the fine-scale inputs
        self.recarve_progress = 1.0     # 1 = idle / done
        self.recarve_error: str | None = None
        self.recarve_seconds: float | None = None
        self._frame_cache: tuple | None = None
        self._state: tuple | None = None     # (updater, the FrameState frame() reuses)
        self._updater = None
        self._updater_key = -1
        self._updater_version = 0
        self._updater_future: tuple | None = None
        self._updater_executor: concurrent.futures.ThreadPoolExecutor | None = None
        self._folds: tuple | None = None         # (wrinkles version, fold map) in use
        self._folds_future: tuple | None = None  # (version, future) being built
        self._build()

    # ------------------------------------------------------------------ setup
    def _note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def _build(self) -> None:
        # the session shares the edited scene: edits change it, then invalidate stages
        self.session = Session(self.scene, size=self.texture_size)
        t0 = time.perf_counter()
        self.body = self.session.body
        self.ts = self.session.texture_space
        self.uv0 = self.session.uv0
        self.wrap_u = self.session.wrap_u
        self.timings["prepare"] = time.perf_counter() - t0
        # fine scale: fields and heights at the viewer's texture size
        self.fields: list[np.ndarray] = []
        self.heights: list[np.ndarray] = []
        try:
            t0 = time.perf_counter()
            if not self.scene.field:
                self._note("no fine-scale wrinkles: the scene has no [[field]] tables")
            else:
                fields, heights = self.session.fine(self.texture_size)
                self.fields, self.heights = list(fields), list(heights)
                self.timings["carve"] = time.perf_counter() - t0
        except ImportError as e:
            self._note(f"no fine-scale wrinkles in this build ({e.name} is missing)")
        if not self.heights:
            blank = np.ones((self.texture_size, self.texture_size))
            self.heights = [blank, blank.copy()]
        # large scale and the mesh drawn
        self._build_large()
        self.mesh_fields = self._fields_for_mesh(self.fields) if self.fields else \
            [np.zeros((len(self.V_rest), 2))] * 2
        self._build_animation()
        self._build_updater()

    def _build_large(self) -> None:
        """The mesh drawn (refined around the wrinkles if the scene says so) and its WrinkleSet.

        Refinement is done once, for the wrinkles the scene opened with
        (:attr:`refined_for`); later edits move the wrinkles on that mesh
        without re-refining it, so the vertex ids stay valid while editing.
        """
        s = self.session
        self.refined_for = None
        self.wrinkles = None
        large = self.scene.large
        t0 = time.perf_counter()
        refined = s.refined
        if refined.report is not None:
            self.refined_for = copy.deepcopy(large.wrinkles)
            self.timings["refine"] = time.perf_counter() - t0
        self.attributes = s.attributes
        if large.wrinkles:
            try:
                t0 = time.perf_counter()
                self.wrinkles = s.wrinkles
                self.timings["wrinkles"] = time.perf_counter() - t0
            except ImportError as e:
                self._note(f"no large-scale wrinkles in this build ({e.name} is missing)")
        self.V_rest = s.V
        self.F = s.F
        self.UV = s.UV
        self.rest_space = s.rest_space      # UV with wrap_u, as one TextureSpace
        self.versions["mesh"] += 1
        self._touch_geometry()

    def _fields_for_mesh(self, fields: list) -> list[np.ndarray]:
        """Direction fields at the vertices of the mesh drawn: ``session.P @ f``."""
        return [self.session.carry(np.asarray(f, dtype=np.float64)) for f in fields]

    def _build_animation(self) -> None:
        """An animator ``V(t)`` of the mesh drawn, or None (the scene shows its rest pose)."""
        self.animator = None
        self.duration = 0.0
        self.notes = [n for n in self.notes if not n.startswith("no animation")]
        spec = self.scene.animation
        if getattr(spec, "kind", "none") in ("none", "", None):
            self._note("no animation: the scene's [animation] kind is none")
            return
        try:
            self.session.invalidate("animation")  # the scene's [animation] may have changed
            self.animator = self.session.animator
        except ImportError as e:
            self._note(f"no animation in this build ({e.name} is missing)")
            return
        except SkinwrinklesError:
            raise
        if self.animator is None:
            self._note("no animation for this scene in this build")
            return
        self.duration = float(self.animator.duration)

    def _build_updater(self) -> None:
        """Mark the per-frame updater (shrinkage, modulation, displacement) out of date.

        It is rebuilt for the current fields and wrinkles: at once the first
        time (so the first animated frame is exact), in the background after
        an edit (it precomputes the rays of Equation 4, a few hundred ms on a
        refined hand); until it is ready, animated frames displace the large
        wrinkles by ``M(0) S = r S`` (see :meth:`frame`).
        """
        self._updater_version += 1
        self._touch_geometry()

    def _updater_inputs(self):
        """A snapshot of what the FrameUpdater reads (safe to use from another thread)."""
        return list(self.mesh_fields), self.session.r_fine, snapshot_wrinkles(self.wrinkles)

    def _make_updater(self, inputs):
        fields, r_fine, ws = inputs
        t0 = time.perf_counter()
        # two threads where there are two cores: the frame's two halves side by side
        # (core.concurrency.run_pair; on a busy machine it falls back to one)
        u = self.session.make_updater(fields=fields, wrinkles=ws, r_fine=r_fine,
                                      threads=2 if (os.cpu_count() or 1) >= 2 else 1)
        return u, time.perf_counter() - t0

    def _get_updater(self):
        """The FrameUpdater of the current fields and wrinkles, or None while it is rebuilt."""
        version = self._updater_version
        if self._updater is not None and self._updater_key == version:
            return self._updater
        if self._updater is None or not self.background:
            self._updater, secs = self._make_updater(self._updater_inputs())
            self._updater_key = version
            self.timings["updater_build"] = secs
            return self._updater
        if self._updater_future is None:
            inputs = self._updater_inputs()
            self._updater_future = (version, self._background().submit(self._make_updater, inputs))
        return None

    def _background(self) -> concurrent.futures.ThreadPoolExecutor:
        """The one worker thread that rebuilds the updater and the fold map."""
        if self._updater_executor is None:
            self._updater_executor = concurrent.futures.ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="skinwrinkles-updater")
        return self._updater_executor

    def _finished(self, attr: str, what: str):
        """(version, result) of the background job in ``self.<attr>`` once it is done and
        taken; None while it runs, when there is none, or when it failed (said, as ``what``)."""
        job = getattr(self, attr)
        if job is None or not job[1].done():
            return None
        setattr(self, attr, None)
        try:
            return job[0], job[1].result()
        except Exception as e:  # the fast path stays; say why
            self._note(f"{what} failed: {type(e).__name__}: {e}")
            return None

    def _poll_updater(self) -> bool:
        done = self._finished("_updater_future", "shrinkage update")
        if done is None:
            return False
        version, (u, secs) = done
        self._updater, self._updater_key = u, version
        self.timings["updater_build"] = secs
        self._touch_geometry()
        return True

    # ------------------------------------------------------------ the frame
    def _touch_geometry(self) -> None:
        self.versions["geometry"] += 1
        self._frame_cache = None

    def frame(self) -> FrameInputs:
        """The renderer's inputs at the current time (cached until something changes).

        At rest (no animation) shrinkage is zero, so every wrinkle is scaled by
        M(0) = r: the large wrinkles are displaced by ``r_i S_i(l)`` along the
        rest normals without building the shrinkage operator, which keeps
        on-the-fly edits cheap. An animated frame goes through
        :class:`skinwrinkles.dynamics.frame.FrameUpdater`, into the arrays of the
        previous animated frame (copy them to keep a frame beyond the next).

        Returns
        -------
        FrameInputs
            Positions (mm), normals and fine shrinkage.
        """
        per_pixel = self.folds_per_pixel()
        key = (self.time if self.animator is not None else 0.0, self.versions["geometry"],
               per_pixel)
        if self._frame_cache is not None and self._frame_cache[0] == key:
            return self._frame_cache[1]
        t0 = time.perf_counter()
        updater = self._get_updater() if self.animator is not None else None
        if updater is not None:
            V = np.asarray(self.animator(self.time), dtype=np.float64)
            # with the fold map shown, the fragment shader tilts the normals: the
            # update leaves the fold normals out (a fifth of it)
            # the previous frame's arrays overwritten (no allocation per frame)
            reuse = self._state[1] if self._state is not None and self._state[0] is updater \
                else None
            st = updater.update(V, out=reuse, folds_per_pixel=per_pixel)
            self._state = (updater, st)
            out = FrameInputs(np.asarray(st.V), np.asarray(st.N), np.asarray(st.s_fine),
                              getattr(st, "fold", None))
        else:  # at rest, or animated while the updater is rebuilt after an edit
            V = None if self.animator is None else self.animator(self.time)
            out = self.session.rest_frame(V, wrinkles=self.wrinkles)
        self.timings["frame_update"] = time.perf_counter() - t0
        self._frame_cache = (key, out)
        return out

    def folds_per_pixel(self) -> bool:
        """Whether the window shades the folds per fragment now: the fold map of the
        wrinkles as edited is there and ``render.fold_shading`` is on.

        Returns
        -------
        bool
        """
        ws = self._fold_version()
        return bool(ws is not None and self._folds is not None and self._folds[0] == ws
                    and getattr(self.scene.render, "fold_shading", True))

    def frame_state(self):
        """The FrameUpdater's full result (s_large, m_fine, ...) at the current time.

        Returns
        -------
        FrameState or None
            None for a still scene or while the updater is rebuilt after an edit.
        """
        updater = self._get_updater() if self.animator is not None else None
        if updater is None:
            return None
        return updater.update(np.asarray(self.animator(self.time), dtype=np.float64))

    def _fold_version(self):
        """The wrinkles a fold map is of: the set itself (not its id, which a new set may
        reuse) and its edit count."""
        ws = self.wrinkles
        return None if ws is None or not ws.wrinkles else _FoldKey(ws, getattr(ws, "version", 0))

    def fold_map(self) -> np.ndarray | None:
        """The large wrinkles' slopes in texture space for per-fragment fold shading.

        :func:`skinwrinkles.wrinkles.large_scale.fold_map` of the wrinkles as edited
        (what ``render`` uploads with ``Renderer.set_folds``). Built at once the first
        time; after an edit (0.1 to 1 s) in the background, and None until it is
        ready, so the edited frames are shaded by their vertex normals meanwhile
        rather than by the slopes of the old curves. ``versions["folds"]`` is bumped
        when what this returns changes.

        Returns
        -------
        (S, S, 2) float32 ndarray or None
            None without large wrinkles, or while the map is rebuilt.
        """
        from skinwrinkles.wrinkles.large_scale import WrinkleSet, fold_map
        want = self._fold_version()
        if want is None or not isinstance(self.wrinkles, WrinkleSet):
            if self._folds is not None:
                self._folds = None
                self.versions["folds"] += 1
            return None
        if self._folds is not None and self._folds[0] == want:
            return self._folds[1]
        if self._folds is not None:           # the old curves' slopes: not shown any more
            self._folds = None
            self.versions["folds"] += 1
        if self._folds_future is None and (not self.background or not self.versions["folds"]):
            t0 = time.perf_counter()
            self._folds = (want, fold_map(self.wrinkles)[0])
            self.timings["fold_map"] = time.perf_counter() - t0
            self.versions["folds"] += 1
            return self._folds[1]
        if self._folds_future is None:
            ws = copy.copy(self.wrinkles)     # WrinkleSet.update replaces list items
            ws.wrinkles, ws.fields = list(ws.wrinkles), list(ws.fields)

            def build(ws=ws):
                t0 = time.perf_counter()
                return fold_map(ws)[0], time.perf_counter() - t0
            self._folds_future = (want, self._background().submit(build))
        return None

    def _poll_folds(self) -> bool:
        done = self._finished("_folds_future", "fold map")      # (vertex normals meanwhile)
        if done is None:
            return False
        version, (grad, secs) = done
        if version != self._fold_version():
            self.fold_map()                    # edited again meanwhile: build that one
            return False
        self._folds = (version, grad)
        self.timings["fold_map"] = secs
        self.versions["folds"] += 1
        return True

    def frame_at(self, t: float) -> FrameInputs:
        """Move the clock to ``t`` and return that frame (as :meth:`frame`).

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        FrameInputs
            Positions (mm), normals and fine shrinkage.
        """
        self.time = float(t)
        return self.frame()

    @property
    def animated(self) -> bool:
        """The scene moves (its animator is set up)."""
        return self.animator is not None

    def times(self, frames: int | None = None) -> np.ndarray:
        """Animation times of ``frames`` frames.

        Parameters
        ----------
        frames : int, optional
            Number of frames (default the scene's ``animation.frames``).

        Returns
        -------
        (frames,) float ndarray
            Seconds (zeros for a still scene).
        """
        if self.animator is None:
            return np.zeros(int(frames or 1))
        return self.session.times(frames)

    # ------------------------------------------------------------ playback
    def play(self) -> None:
        """Start the clock (from the start if it stopped at the end)."""
        if self.animator is not None and self.time >= self.duration > 0:
            self.time = 0.0
        self.playing = self.animator is not None

    def pause(self) -> None:
        """Stop the clock where it is."""
        self.playing = False

    def toggle_play(self) -> None:
        """Start the clock, or stop it when it runs."""
        self.pause() if self.playing else self.play()

    def scrub(self, t: float) -> None:
        """Jump to time ``t``, clamped into the animation.

        Parameters
        ----------
        t : float
            Time, seconds.
        """
        self.time = float(min(max(t, 0.0), self.duration))

    def step(self, dt: float) -> None:
        """Advance the clock by ``dt`` when playing (loops if the scene says so).

        Parameters
        ----------
        dt : float
            Seconds.
        """
        if not self.playing or self.duration <= 0:
            return
        t = self.time + dt * self.speed
        if t > self.duration:
            if getattr(self.scene.animation, "loop", False):
                t = t % self.duration
            else:  # stop at the end; play again starts over
                t = self.duration
                self.playing = False
        self.time = t

    # --------------------------------------------------------- on-the-fly edits
    def set_animation(self, **values) -> None:
        """Change the ``[animation]`` section (preset, strength, duration, loop, ...).

        The rig and its keyframes are rebuilt (cheap: the shrinkage operator
        does not depend on the animation); the clock is clamped into the new
        animation.

        Parameters
        ----------
        **values
            Keys of that section and their new values.

        Raises
        ------
        SceneError
            An animation the part cannot do (the old one stays in place).
        """
        old = self.scene.animation
        self.scene.animation = _revalidate(old, values, "animation", self.file)
        try:
            self._build_animation()
        except SkinwrinklesError:
            self.scene.animation = old
            self._build_animation()
            raise
        self.scrub(self.time)
        self._touch_geometry()

    def set_skin(self, **values) -> None:
        """Change the skin colour (Equation 6): melanin, hemoglobin, base, a_m, a_h.

        Parameters
        ----------
        **values
            Keys of that section and their new values.
        """
        self.scene.skin = _revalidate(self.scene.skin, values, "skin", self.file)
        self.versions["look"] += 1

    def set_render(self, **values) -> None:
        """Change rendering options: bump strength, bump_enabled, light, camera defaults.

        Parameters
        ----------
        **values
            Keys of that section and their new values.
        """
        self.scene.render = _revalidate(self.scene.render, values, "render", self.file)
        self.versions["look"] += 1

    def set_wrinkle(self, i: int, **values) -> None:
        """Change large wrinkle ``i`` (depth, width, r, taper, control); applies at once.

        Parameters
        ----------
        i : int
            The wrinkle's index in ``large.wrinkles``.
        **values
            Its keys and new values (depth and width in mm, control in texture space).
        """
        ws = self.scene.large.wrinkles
        if not 0 <= i < len(ws):
            raise UsageError(f"there is no large wrinkle {i}", place="large.wrinkles",
                             fix=f"the scene has {len(ws)} (numbered from 0)")
        new = _revalidate(ws[i], values, f"large.wrinkles[{i}]", self.file)
        ws[i] = new
        if self.wrinkles is not None:
            t0 = time.perf_counter()
            self.wrinkles.update(i, new)
            self.timings["wrinkle_edit"] = time.perf_counter() - t0
        self._build_updater()  # its displacement matrix holds the old profile

    def move_control_point(self, i: int, j: int, uv) -> None:
        """Move control point ``j`` (0..3) of large wrinkle ``i`` to texture point ``uv``.

        Parameters
        ----------
        i : int
            The wrinkle's index.
        j : int
            The control point, 0..3.
        uv : (2,) array_like
            Texture space (clamped into [0, 1]^2).
        """
        control = [list(map(float, p)) for p in self.scene.large.wrinkles[i].control]
        control[j] = clamp_uv(uv)
        self.set_wrinkle(i, control=control)

    # ------------------------------------------------------- fine-scale edits
    def set_fine_param(self, name: str, value) -> None:
        """Change one of Equation 1's coefficients (or another ``[fine]`` key); re-carves.

        ``r_fine`` (Equation 5's r of the fine wrinkles) and ``bump_depth_mm``
        change how the heights are shown, not the furrows: no re-carve.

        Parameters
        ----------
        name : str
            The ``[fine]`` key.
        value : float or int
            Its new value (checked against the key's range).
        """
        self.scene.fine = _revalidate(self.scene.fine, {name: value}, "fine", self.file)
        if name in ("r_fine", "bump_depth_mm"):
            self.versions["heights"] += 1  # re-upload with the new r
            self._build_updater()
            return
        self._recarve()

    def seed_value(self) -> int:
        """The scene's seed.

        Returns
        -------
        int
        """
        return int(self.scene.scene.seed)

    def set_seed(self, seed: int) -> None:
        """Change the scene's seed; re-carves.

        Parameters
        ----------
        seed : int
            In [0, 2**32 - 1].
        """
        self.scene.scene = _revalidate(self.scene.scene, {"seed": int(seed)}, "scene", self.file)
        self._recarve()

    def direction_vectors(self) -> list[list[tuple[np.ndarray, np.ndarray]]]:
        """Each direction vector's anchor and arrow tip, per field.

        Returns
        -------
        list of list of (anchor, tip)
            (2,) ndarrays, texture space.
        """
        out = []
        for spec in self.scene.field:
            vs = []
            for v in spec.vectors:
                a = self._anchor_uv(v)
                vs.append((a, arrow_tip(a, _vector_direction(v), v.magnitude)))
            out.append(vs)
        return out

    def _anchor_uv(self, v) -> np.ndarray:
        """Where a direction vector acts: the texture point of the vertex it resolves to."""
        vid = int(getattr(v, "vertex", -1))
        if vid < 0 and getattr(v, "near_uv", None):
            vid = int(np.argmin(np.sum((self.uv0 - space_uv(self.ts, v.near_uv)) ** 2, axis=1)))
        if vid < 0 and getattr(v, "near_point", None):
            vid = int(np.argmin(np.sum((self.body.V - np.asarray(v.near_point)) ** 2, axis=1)))
        return self.uv0[max(vid, 0)].copy()

    def add_direction_vector(self, field: int, uv, direction, magnitude: float) -> int:
        """Add a direction vector at texture point ``uv`` to field ``field``; re-carves.

        Parameters
        ----------
        field : int
            The field's index.
        uv : (2,) array_like
            Where, texture space (clamped into [0, 1]^2).
        direction : (2,) array_like
            Direction, texture space.
        magnitude : float
            In [0, 1].

        Returns
        -------
        int
            The new vector's index in that field.
        """
        from skinwrinkles.fields.direction_field import DirectionVector
        spec = self._field(field)
        new = _make_vector(DirectionVector, scene_uv(self.ts, clamp_uv(uv)), direction, magnitude)
        new = _revalidate(new, {}, f"field[{field}].vectors[{len(spec.vectors)}]", self.file)
        spec.vectors.append(new)
        self._recarve()
        return len(spec.vectors) - 1

    def drag_direction_vector(self, field: int, j: int, uv=None, direction=None,
                              magnitude: float | None = None) -> None:
        """Move vector ``j`` of field ``field`` to ``uv`` and/or turn or scale it; re-carves.

        Parameters
        ----------
        field : int
            The field's index.
        j : int
            The vector's index.
        uv : (2,) array_like, optional
            New place, texture space.
        direction : (2,) array_like, optional
            New direction, texture space.
        magnitude : float, optional
            New magnitude, in [0, 1].
        """
        spec = self._field(field)
        if not 0 <= j < len(spec.vectors):
            raise UsageError(f"field {field} has no vector {j}", place=f"field[{field}]",
                             fix=f"it has {len(spec.vectors)} (numbered from 0)")
        old = spec.vectors[j]
        changes: dict[str, Any] = {}
        if uv is not None:
            changes.update(near_uv=scene_uv(self.ts, clamp_uv(uv)), vertex=-1, near_point=[])
        if direction is not None:
            changes.update(_direction_changes(old, direction))
        if magnitude is not None:
            changes["magnitude"] = float(min(max(magnitude, 0.0), 1.0))
        spec.vectors[j] = _revalidate(old, changes, f"field[{field}].vectors[{j}]", self.file)
        self._recarve()

    def remove_direction_vector(self, field: int, j: int) -> None:
        """Remove vector ``j`` of field ``field`` (a field keeps at least one); re-carves.

        Parameters
        ----------
        field : int
            The field's index.
        j : int
            The vector's index.
        """
        spec = self._field(field)
        if len(spec.vectors) <= 1:
            raise UsageError("a direction field needs at least one vector",
                             place=f"field[{field}]", fix="add another before removing this one")
        del spec.vectors[j]
        self._recarve()

    def _field(self, k: int):
        if not 0 <= k < len(self.scene.field):
            raise UsageError(f"there is no direction field {k}", place="field",
                             fix=f"the scene has {len(self.scene.field)} (numbered from 0)")
        return self.scene.field[k]

    # ------------------------------------------------------- re-carving
    def _payload(self, scene) -> dict:
        """What a carving job needs (picklable: it may go to the worker process)."""
        return {"scene": scene, "body": self.body, "ts": self.ts, "size": self.texture_size}

    def _carve_all(self, scene, progress) -> tuple[list, list]:
        """Fields and heights of a scene snapshot."""
        return carve_job(self._payload(scene), progress)

    def _recarve(self) -> None:
        self._generation += 1
        if not self.background:
            self._run_carve_sync()
            return
        with self._lock:
            if self._future is not None and not self._future.done():
                self._pending = True  # coalesce: one more carving when this one ends
                return
            self._start_carve()

    def start_worker(self) -> None:
        """Start the carving process now (the window does, so the first edit needs no wait)."""
        if self.background and self.carver == "process" and self._worker is None:
            try:
                self._worker = CarveWorker()
            except OSError as e:
                self._note(f"carving in a thread (the worker process did not start: {e})")
                self.carver = "thread"

    def _start_carve(self) -> None:
        snapshot = copy.deepcopy(self.scene)
        self._future_gen = self._generation
        self._future_t0 = time.perf_counter()
        self.recarve_progress = 0.0
        self.recarve_error = None
        self._pending = False
        if self.carver == "process":
            self.start_worker()
            if self._worker is not None and not self._worker.alive:
                self._note(f"carving in a thread ({self._worker.error or 'the worker stopped'})")
                self._worker.close()
                self._worker = None
                self.carver = "thread"
        if self.carver == "process" and self._worker is not None:
            self._future = self._worker.submit(self._payload(snapshot), self._progress_callback())
            return
        if self._executor is None:
            self._executor = concurrent.futures.ThreadPoolExecutor(
                max_workers=1, thread_name_prefix="skinwrinkles-carve")
        self._future = self._executor.submit(self._carve_all, snapshot, self._progress_callback())

    def _progress_callback(self):
        def progress(*args, **kwargs):
            # accept (fraction), (done, total) or a tqdm-like update(n) with total
            try:
                if len(args) >= 2 and args[1]:
                    self.recarve_progress = float(args[0]) / float(args[1])
                elif len(args) == 1:
                    self.recarve_progress = float(args[0])
            except (TypeError, ValueError):
                pass
        return progress

    def _run_carve_sync(self) -> None:
        t0 = time.perf_counter()
        try:
            result = self._carve_all(copy.deepcopy(self.scene), None)
        except SkinwrinklesError as e:
            self.recarve_error = e.line()
            return
        self._swap_in(result, time.perf_counter() - t0)

    def _swap_in(self, result, seconds: float) -> None:
        self.fields, self.heights = result
        self.mesh_fields = self._fields_for_mesh(self.fields)
        self.recarve_seconds = seconds
        self.recarve_progress = 1.0
        self.versions["heights"] += 1
        self._build_updater()  # shrinkage follows the new field directions

    @property
    def carried_mesh(self):
        """What ``part.select`` left out (eyes, teeth...), drawn beside the body: the session's."""
        return self.session.carried_mesh

    def carried_at(self, t: float):
        """:attr:`carried_mesh` posed at time ``t`` (:meth:`Session.carried_at`).

        Parameters
        ----------
        t : float
            Time, seconds.

        Returns
        -------
        (k, 3) float ndarray or None
        """
        return self.session.carried_at(t)

    @property
    def carving(self) -> bool:
        """Whether a re-carve is running, queued, or done but not yet swapped in by :meth:`poll`."""
        return self._future is not None or self._pending

    @property
    def updating(self) -> bool:
        """The frame updater is being rebuilt in the background after an edit."""
        return self._updater_future is not None

    @property
    def busy(self) -> bool:
        """A re-carve, a rebuild of the frame updater or of the fold map is still to be
        swapped in."""
        return (self.carving or self._updater_future is not None
                or self._folds_future is not None)

    def poll(self) -> bool:
        """Swap in a finished re-carve (call once per frame).

        Returns
        -------
        bool
            True when the heights changed.
        """
        self._poll_updater()
        self._poll_folds()
        with self._lock:
            fut = self._future
            if fut is None or not fut.done():
                return False
            self._future = None
            changed = False
            try:
                gen, result = self._future_gen, fut.result()
                secs = time.perf_counter() - self._future_t0
            except Exception as e:  # shown in the panel; the old heights stay
                self.recarve_error = e.line() if isinstance(e, SkinwrinklesError) else \
                    f"re-carve failed: {type(e).__name__}: {e}"
                self.recarve_progress = 1.0
            else:
                if gen == self._generation or not self._pending:
                    self._swap_in(result, secs)
                    changed = True
            if self._pending:
                self._start_carve()
            return changed

    def wait(self, timeout: float = 120.0) -> bool:
        """Block until no re-carve or updater rebuild is pending, swapping results in.

        Used by the headless mode and the tests, so that a frame after ``wait``
        shows every edit exactly.

        Parameters
        ----------
        timeout : float
            Longest wait, seconds.

        Returns
        -------
        bool
            Whether the heights changed.
        """
        end = time.monotonic() + timeout
        changed = False
        while time.monotonic() < end:
            changed |= self.poll()
            if not self.carving and self.animator is not None:
                self._get_updater()  # start the rebuild an edit asked for
            if self._folds_future is None:
                self.fold_map()      # and the fold map's
            if not self.busy:
                return changed
            time.sleep(0.01)
        raise TimeoutError("the background re-carve did not finish")

    def close(self) -> None:
        """Stop the background thread (a running carving is left to finish)."""
        for ex in (self._executor, self._updater_executor):
            if ex is not None:
                ex.shutdown(wait=False, cancel_futures=True)
        self._executor = self._updater_executor = None
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    # --------------------------------------------------------- generic edits
    def set_value(self, key: str, value) -> None:
        """Apply one ``section.key = value`` edit through the matching method.

        Parameters
        ----------
        key : str
            ``skin.*``, ``render.*``, ``fine.*``, ``animation.*``, ``scene.seed``,
            ``large.wrinkles.I.*`` (or ``large.wrinkles[I].*``),
            ``field.K.vectors.J.*``.
        value : object
            The new value (as :func:`parse_setting` reads it).

        Raises
        ------
        UsageError
            A key the viewer cannot change while it runs (the part, the mapping).
        """
        parts = key.replace("[", ".").replace("]", "").split(".")
        head = parts[0]
        bad = UsageError(f"the viewer cannot set '{key}'", place="--set",
                         fix="use skin.*, render.*, fine.*, animation.*, scene.seed, large.wrinkles.I.* "
                             "or field.K.vectors.J.*; edit the scene file for the rest")
        if len(parts) == 2 and head == "skin":
            self.set_skin(**{parts[1]: value})
        elif len(parts) == 2 and head == "render":
            self.set_render(**{parts[1]: value})
        elif len(parts) == 2 and head == "animation":
            self.set_animation(**{parts[1]: value})
        elif len(parts) == 2 and head == "fine":
            self.set_fine_param(parts[1], value)
        elif parts == ["scene", "seed"]:
            self.set_seed(value)
        elif len(parts) == 4 and head == "large" and parts[1] == "wrinkles" and parts[2].isdigit():
            self.set_wrinkle(int(parts[2]), **{parts[3]: value})
        elif (len(parts) == 5 and head == "field" and parts[1].isdigit() and parts[2] == "vectors"
              and parts[3].isdigit()):
            k, j, name = int(parts[1]), int(parts[3]), parts[4]
            spec = self._field(k)
            if not 0 <= j < len(spec.vectors):
                raise bad
            spec.vectors[j] = _revalidate(spec.vectors[j], {name: value},
                                          f"field[{k}].vectors[{j}]", self.file)
            self._recarve()
        else:
            raise bad

    # ------------------------------------------------------- inference (issue 15)
    def infer(self, options=None, frames: int | None = None) -> int:
        """Fill the scene's fields and large wrinkles from its current animation.

        The "Infer" button: :func:`skinwrinkles.inference.scenes.infer_scene`
        on the edited scene (its animation, preset and strength as set now);
        the inferred ``[[field]]`` and ``[[large.wrinkles]]`` replace the
        scene's, the mesh is rebuilt (refined around the new wrinkles) and
        re-carved, and they are edited like any others afterwards.

        Parameters
        ----------
        options : InferOptions, optional
            The inference's options (default the defaults).
        frames : int, optional
            Animation frames used as poses (default the scene's).

        Returns
        -------
        int
            The number of large-wrinkle entries now in the scene.

        Raises
        ------
        SceneError
            The scene has no animation.
        """
        from skinwrinkles.inference.scenes import infer_scene
        self.wait()
        t0 = time.perf_counter()
        new, _, _ = infer_scene(self.scene, options, frames=frames)
        self.scene.field = copy.deepcopy(new.field)
        self.scene.large = copy.deepcopy(new.large)
        self._build()
        self.versions["heights"] += 1
        self.timings["infer"] = time.perf_counter() - t0
        return len(self.scene.large.wrinkles)

    # --------------------------------------------------------------- saving
    def save_scene(self, path: str | Path, as_path: str | Path | None = None) -> Path:
        """Write the edited scene as TOML (atomically); it loads back equal.

        Like "save as": paths in the scene that are relative to its folder (the
        mesh file, ``multipart.from_scene``) are rewritten relative to the new
        file's folder, and the scene's path becomes the new one, so the saved
        scene opens from wherever it was written.

        Parameters
        ----------
        path : path-like
            The ``.toml`` to write.
        as_path : str or Path, optional
            Where the file will be read from, when it is written elsewhere
            first (an output folder's staging folder, moved on success):
            relative paths are made relative to its folder and the scene's
            path becomes it. Default ``path``.

        Returns
        -------
        Path
            The file written.
        """
        import os

        from skinwrinkles.scene import save_scene
        dest = Path(as_path if as_path is not None else path).resolve()
        old = self.scene.folder
        part = self.scene.part
        if getattr(part, "mesh", "") and not Path(part.mesh).is_absolute():
            src = (old / part.mesh).resolve()
            self.scene.part = dataclasses.replace(part, mesh=os.path.relpath(src, dest.parent))
        mp = getattr(self.scene, "multipart", None)
        name = getattr(mp, "from_scene", "")
        if name and not Path(name).is_absolute() and (old / name).is_file():
            src = (old / name).resolve()
            self.scene.multipart = dataclasses.replace(
                mp, from_scene=os.path.relpath(src, dest.parent))
        out = save_scene(self.scene, path)
        self.scene.path = dest
        return out


# ---------------------------------------------------------------- helpers
class _FoldKey:
    """A WrinkleSet and its version, equal only for the same set (``is``) and version."""

    __slots__ = ("ws", "version")

    def __init__(self, ws, version: int) -> None:
        self.ws, self.version = ws, version

    def __eq__(self, other) -> bool:
        return (isinstance(other, _FoldKey) and other.ws is self.ws
                and other.version == self.version)

    __hash__ = None  # type: ignore[assignment]


def _vector_direction(v) -> np.ndarray:
    """A DirectionVector's texture-space direction (from ``direction`` or ``angle``)."""
    d = getattr(v, "direction", None)
    if d is not None and len(d) == 2:
        return np.asarray(d, dtype=np.float64)
    a = np.radians(float(getattr(v, "angle", 0.0) or 0.0))   # (none: a magnitude only)
    return np.array([np.cos(a), np.sin(a)])


def _direction_changes(v, direction) -> dict:
    d = np.asarray(direction, dtype=np.float64).reshape(2)
    names = {f.name for f in dataclasses.fields(v)}
    if "direction" in names:
        out: dict[str, Any] = {"direction": [float(d[0]), float(d[1])]}
        if "angle" in names:
            out["angle"] = None
        return out
    return {"angle": float(np.degrees(np.arctan2(d[1], d[0])))}


def _make_vector(cls, uv, direction, magnitude) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    kw: dict[str, Any] = {"magnitude": float(min(max(magnitude, 0.0), 1.0))}
    if "near_uv" in names:
        kw["near_uv"] = uv
    d = np.asarray(direction, dtype=np.float64).reshape(2)
    if "direction" in names:
        kw["direction"] = [float(d[0]), float(d[1])]
    else:
        kw["angle"] = float(np.degrees(np.arctan2(d[1], d[0])))
    return cls(**kw)
