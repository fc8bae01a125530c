"""skinwrinkles: wrinkles on human skin, after Bando, Kuratate and Nishita (2002).

The public functions take and return plain numpy arrays (V, F, UV as libigl
does) and are imported lazily, so ``import skinwrinkles`` is cheap.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# public name -> module that defines it ("module:attr" where the names differ)
_API = {
    "Mesh": "mesh.mesh",
    "load_mesh": "io.meshes",
    "save_mesh": "io.meshes",
    "validate_mesh": "mesh.mesh",
    "load_part": "mesh.parts",
    "list_parts": "mesh.parts",
    "texture_map": "texture.space",
    "mapping_report": "texture.space",
    "interpolate_direction_field": "fields.direction_field",
    "carve_furrows": "wrinkles.furrows",
    "FurrowParams": "wrinkles.furrows",
    "normal_map": "wrinkles.furrows",
    "shape_function": "wrinkles.large_scale",
    "Wrinkle": "wrinkles.large_scale",
    "refine_mesh": "wrinkles.refinement",
    "shrinkage": "dynamics.shrinkage",
    "modulation": "dynamics.modulation",
    "skin_color": "render.skin_color",
    "compare_meshes": "experiments.compare:compare",
    "load_scene": "scene",
    "Scene": "scene",
    "SkinwrinklesError": "core.errors",
}

__all__ = sorted(_API)

# These public functions share their module's name. Bound here, eagerly, so that
# `skinwrinkles.shrinkage` is the function even after another module has imported
# the submodule `skinwrinkles.dynamics.shrinkage` (importing a submodule sets the package
# attribute of that name, once, on first import). They import only numpy.
from skinwrinkles.dynamics.modulation import modulation  # noqa: E402
from skinwrinkles.dynamics.shrinkage import shrinkage  # noqa: E402
from skinwrinkles.render.skin_color import skin_color  # noqa: E402


def __getattr__(name: str):
    if name in _API:
        # "module:attr" where the public name differs from the module's own
        mod, _, attr = _API[name].partition(":")
        module = importlib.import_module(f".{mod}", __name__)
        return getattr(module, attr or name)
    raise AttributeError(f"module 'skinwrinkles' has no attribute '{name}'")


def __dir__():
    return __all__
