"""The one place that turns a scene into its runtime.

:class:`Session` (in :mod:`skinwrinkles.session.runtime`) builds a scene's
stages lazily: body, texture space, direction fields, fine heights, the
refined rest mesh with its interpolation matrix, the large wrinkles, the rig
and the per-frame updater. The front ends (commands, viewer, demo) go through
it and the helpers here, never through the stage builders directly.
"""

from skinwrinkles.session.edits import edit_timings
from skinwrinkles.session.rendering import RenderResult, render_scene
from skinwrinkles.session.runtime import (Animator, FrameInputs, FrameState, Refined, Session,
                                          build_animation, fine_job, r_fine_of, snapshot_wrinkles,
                                          with_preset)

__all__ = ["Session", "FrameInputs", "FrameState", "Animator", "Refined", "fine_job",
           "r_fine_of", "with_preset", "build_animation", "snapshot_wrinkles", "render_scene",
           "RenderResult", "edit_timings"]
