"""One module per subcommand of the command line: ``add_arguments`` and ``run``."""

from pathlib import Path

__all__ = ["scene_inputs", "OUTPUTS"]

OUTPUTS = {
    "demo": None,        # the gallery's figures: any name
    "map": ("uv.npy", "field_*.npy", "fig3.png", "fig4a.png", "fig4b.png", "map.json"),
    "fine": ("height.png", "height_*.png", "preview_height.png", "preview_height_*.png",
             "normal.png", "preview_normal.png", "height.exr", "height_*.exr", "normal.exr",
             "fine.json"),
    "large": ("refined.obj", "wrinkled.obj", "large.json"),
    "animate": ("frame_*.obj", "height_*.png", "shrinkage_*_*.png", "animate.json"),
    "render": ("frame_*.png", "render.mp4", "render.json"),
    "view": ("frame_*.png", "ui.png", "scene.toml", "view.json"),
    "compare": ("compare.json", "heat_a.png", "heat_b.png"),
    "forehead": ("forehead_*.png", "forehead.json"),
    "export": ("wrinkled.glb", "wrinkled.obj", "wrinkled.mtl", "frame_*.glb", "frame_*.obj",
               "frame_*.mtl", "frame_*_height.png", "frame_*_normal.png", "base_color.png",
               "normal.png", "normal16.png", "height.png", "height_*.png", "export.json"),
}
"""Per command, the names it writes into ``--out`` (glob patterns; None: any name)."""


def scene_inputs(scene) -> list[Path]:
    """The files a scene is read from: the scene file, its mesh, ``multipart.from_scene``.

    Parameters
    ----------
    scene : Scene
        A loaded scene.

    Returns
    -------
    list of Path
        The files that exist (a command must not write over any of them).
    """
    out = []
    if scene.path is not None:
        out.append(Path(scene.path))
    folder = scene.folder
    mesh = getattr(scene.part, "mesh", "")
    if mesh:
        out.append(folder / mesh)
    first = getattr(getattr(scene, "multipart", None), "from_scene", "")
    if first and (folder / first).is_file():
        out.append(folder / first)
    return [p for p in out if p.is_file()]
