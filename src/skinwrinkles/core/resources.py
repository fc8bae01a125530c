"""Refusing up front what would not fit in memory.

Large requests (an 8192 x 8192 height field, a mesh refined to millions of
triangles) are estimated before anything is allocated and refused with a
:class:`~skinwrinkles.core.errors.ResourceError` giving the estimate, so a run never
dies half-way for lack of memory.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from skinwrinkles.core.errors import ResourceError

__all__ = ["available_memory", "address_space_left", "require_memory", "carving_bytes",
           "export_bytes", "disk_free", "require_disk", "require_frames", "frame_bytes",
           "MAX_FRAMES"]

MAX_FRAMES = 100_000
"""The most frames ``animate``, ``export --frames`` and ``render`` write."""

# keep this much for the interpreter, libraries and everything else
_RESERVE = 1 << 30
# under an address-space limit the interpreter is already counted (VmSize): keep this much
_AS_RESERVE = 128 << 20


def address_space_left() -> int | None:
    """Bytes the process may still map under its address-space limit (``ulimit -v``).

    Returns
    -------
    int or None
        ``RLIMIT_AS`` less the process's current virtual size (``VmSize``), or None
        when no such limit is set.
    """
    try:
        import resource
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY or soft < 0:
        return None
    used = 0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    return max(int(soft) - used, 0)


def available_memory() -> int:
    """Bytes of memory available now.

    Returns
    -------
    int
        The smallest of MemAvailable, the cgroup's limit and what the address-space
        limit (``RLIMIT_AS``, :func:`address_space_left`) leaves.
    """
    avail = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        avail = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            raw = open(path).read().strip()
        except OSError:
            continue
        if raw.isdigit():
            avail = min(avail, int(raw))
    left = address_space_left()
    if left is not None:
        avail = min(avail, left)
    return int(avail)


def carving_bytes(size: int, n_fields: int = 2) -> int:
    """Peak bytes of carving ``n_fields`` height fields of ``size`` x ``size`` and writing them.

    Measured (``benchmarks/bench_scale.py``, tracemalloc and peak RSS of
    ``skinwrinkles fine`` at 1024 and 2048): about 26 bytes per texel and field
    (the height as float64, occupancy, furrow ids, mask and the kept results)
    and about 96 shared (triangle ids, the superimposed height, the normal map
    with its float64 temporaries, and the 16-bit PNG encoding), 148 in all for
    two fields; the figures here carry a 10 % margin.

    Parameters
    ----------
    size : int
        The height fields' side, texels.
    n_fields : int
        Height fields carved.

    Returns
    -------
    int
    """
    texels = int(size) * int(size)
    return texels * (28 * int(n_fields) + 104)


def require_memory(nbytes: int, what: str, file: str | None = None,
                   place: str | None = None, fix: str | None = None) -> None:
    """Raise :class:`ResourceError` if ``nbytes`` (plus a reserve) is not available.

    Parameters
    ----------
    nbytes : int
        The estimated peak.
    what : str
        What would need it, for the message.
    file, place, fix : str, optional
        The message's file, place and fix.

    Raises
    ------
    ResourceError
        (exit code 4) with the estimate and what is available.
    """
    avail = available_memory()
    left = address_space_left()
    if nbytes + _RESERVE > avail or (left is not None and nbytes + _AS_RESERVE > left):
        need = f"{nbytes / 2**30:.1f} GiB" if nbytes >= 2**30 / 10 else \
            f"{max(nbytes / 2**20, 0.1):.1f} MiB (and {_RESERVE / 2**30:.0f} GiB kept free)"
        have = avail if left is None else min(avail, left)
        limit = "" if left is None or left > avail else " under the address-space limit (ulimit -v)"
        raise ResourceError(
            f"{what} would need about {need} but only {_gib(have)} is available{limit}",
            file=file, place=place, fix=fix or "ask for a smaller size")


def export_bytes(size: int, n_fields: int = 2) -> int:
    """Peak bytes of ``export`` at texture side ``size``: carving plus baking the maps.

    Parameters
    ----------
    size : int
        The texture side, texels.
    n_fields : int
        Height fields carved.

    Returns
    -------
    int
        :func:`carving_bytes` and what baking holds beside it (the combined height, the
        float64 normal map and its temporaries, the 16- and 8-bit maps, the base
        colour), about 104 bytes a texel more (``benchmarks/bench_estimates.py``).
    """
    return carving_bytes(size, n_fields) + int(size) * int(size) * 104


def frame_bytes(n_vertices: int, n_faces: int, fmt: str = "obj", png16_texels: int = 0,
                png8_texels: int = 0) -> int:
    """Bytes one written frame takes on disk, at most.

    Parameters
    ----------
    n_vertices, n_faces : int
        The frame's mesh.
    fmt : {'obj', 'glb'}
        OBJ text (v, vt, vn and v/vt/vn faces: about 110 bytes a vertex and 80 a
        triangle) or binary glTF (32 and 12).
    png16_texels, png8_texels : int
        Texels of the 16-bit and 8-bit images written with each frame, counted
        uncompressed, three channels (so the estimate errs above).

    Returns
    -------
    int
    """
    per_v, per_f = (110, 80) if fmt == "obj" else (32, 12)
    return (int(n_vertices) * per_v + int(n_faces) * per_f + 6 * int(png16_texels)
            + 3 * int(png8_texels) + 4096)


def disk_free(folder: str | os.PathLike) -> int:
    """Bytes free on the file system that holds ``folder`` (or its nearest existing parent).

    Parameters
    ----------
    folder : path-like
        A folder that may not exist yet.

    Returns
    -------
    int
    """
    p = Path(os.path.abspath(folder))
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return int(shutil.disk_usage(p).free)
    except OSError:
        return 1 << 62


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 / 10 else f"{max(n / 2**20, 0.1):.1f} MiB"


def require_disk(nbytes: int, folder: str | os.PathLike, what: str, place: str | None = None,
                 fix: str | None = None) -> None:
    """Raise :class:`ResourceError` if ``nbytes`` would not fit on ``folder``'s file system.

    Parameters
    ----------
    nbytes : int
        The estimated size of what will be written.
    folder : path-like
        Where it will be written.
    what : str
        What is written, for the message.
    place, fix : str, optional
        The message's place and fix.
    """
    free = disk_free(folder)
    if nbytes > free:
        raise ResourceError(f"{what} would write about {_gib(nbytes)} but only {_gib(free)} "
                            f"is free on {os.path.abspath(folder)}", file=str(folder),
                            place=place, fix=fix or "free some space or write fewer frames")


def require_frames(n_frames: int, per_frame: int, folder: str | os.PathLike,
                   place: str = "--frames") -> None:
    """Refuse more than :data:`MAX_FRAMES` frames, or frames that would not fit on disk.

    Parameters
    ----------
    n_frames : int
        Frames to write.
    per_frame : int
        Bytes a frame takes on disk (:func:`frame_bytes`).
    folder : path-like
        The output folder.
    place : str
        The message's place.
    """
    n = int(n_frames)
    if n > MAX_FRAMES:
        est = f" would write about {_gib(n * per_frame)}" if per_frame else ""
        raise ResourceError(f"{n:,} frames{est}; at most {MAX_FRAMES:,} frames are written",
                            file=str(folder),
                            place=place, fix=f"give at most {MAX_FRAMES:,} frames")
    require_disk(n * int(per_frame), folder, f"{n:,} frames", place=place)
