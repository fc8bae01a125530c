"""Refusing up front what would not fit in memory.

Large requests (an 8192 x 8192 height field, a mesh refined to millions of
triangles) are estimated before anything is allocated and refused with a
:class:`~skinwrinkles.core.errors.ResourceError` giving the estimate, so a run never
dies half-way for lack of memory.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from skinwrinkles.core.errors import ResourceError

__all__ = ["available_memory", "address_space_left", "require_memory", "carving_bytes",
           "heights_bytes", "export_bytes", "mapping_bytes", "obj_load_bytes", "disk_free",
           "require_disk", "require_frames", "frame_bytes", "MAX_FRAMES"]

MAX_FRAMES = 100_000
"""The most frames ``animate``, ``export --frames`` and ``render`` write."""

# keep this much for the interpreter, libraries and everything else
_RESERVE = 1 << 30
# under an address-space limit the interpreter is already counted (VmSize): keep this much
_AS_RESERVE = 128 << 20


def _proc_bytes(path: str, key: str) -> int | None:
    """The ``key: N kB`` line of a /proc file, in bytes (None if absent or unreadable)."""
    try:
        with open(path) as fh:
            for line in fh:
                if line.startswith(key):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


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
    used = _proc_bytes("/proc/self/status", "VmSize:") or 0
    return max(int(soft) - used, 0)


def available_memory() -> int:
    """Bytes of memory available now.

    Returns
    -------
    int
        The smallest of MemAvailable, the cgroup's limit and what the address-space
        limit (``RLIMIT_AS``, :func:`address_space_left`) leaves.
    """
    avail = _proc_bytes("/proc/meminfo", "MemAvailable:")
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

    What ``skinwrinkles fine`` checks (:func:`~skinwrinkles.session.carving.carve_scene`).
    The carving holds per field its height (float32), occupancy (uint8) and furrow
    ids (int32), 9 bytes a texel, and shared by the fields the triangle-id image
    (int32) and the mask, 5 more; the start points are drawn through per-row counts
    (no list of the mapped texels), and the superimposition, the normal map and the
    PNGs are made and written strip by strip (``commands/fine.py``), so nothing else
    of the image's size is held. Measured (``benchmarks/bench_estimates.py table``:
    ``skinwrinkles fine hand --size S``, peak RSS under ``/usr/bin/time -v`` less the
    same command's peak at 64 x 64): 23.0 bytes a texel from 4096 to 16384, with about
    12 MiB more at the small sizes (the strips and the PNG writers of two threads). The
    constant is 15 MiB: the furrows' segment buffers grow by doubling to about 13 MB
    (allocated, not all touched, so the RSS shows less of them than tracemalloc at
    256 x 256, ``tests/test_bad_inputs.py``); the estimate is
    ``1.08 x (S^2 (9 fields + 5) + 15 MiB)``:

    ====  =============  ============  ===========
    size  measured MiB   estimate MiB  ratio
    ====  =============  ============  ===========
    1024  35.2           41.0          1.17
    2048  99.3           115.6         1.16
    4096  372.8          413.6         1.11
    8192  1,479.6        1,606.0       1.09
    16384 5,896.4        6,375.2       1.08
    ====  =============  ============  ===========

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
    return int(1.08 * (texels * (9 * int(n_fields) + 5) + 15 * 2**20))


def heights_bytes(size: int, n_fields: int = 2) -> int:
    """Peak bytes of carving ``n_fields`` height fields of ``size`` x ``size`` for a run.

    What :func:`~skinwrinkles.session.carving.fine_heights_of` checks (``animate``,
    ``render``, ``export``, the viewer): the heights are carved and kept, not
    written, after the rig and the large-scale wrinkles were built. Measured
    (``benchmarks/bench_estimates.py table``: ``skinwrinkles animate hand --size S
    --frames 2``, peak RSS under ``/usr/bin/time -v`` less the same command's peak at
    64 x 64), the peak grows by less than carving's: the carving first fills what
    the earlier stages freed (about 110 MiB), and it holds no normal map or PNG.
    Fitted ``a S^2 + c S + b`` (two fields: 64.2 bytes a texel, 0.097 MiB a row,
    -111 MiB), with an 8 % margin, at least 16 MiB (below about 850 x 850, not
    measured). Since ``fine`` carves in 31 bytes a texel (:func:`carving_bytes`) this
    peak is no longer the carving's but the run's own (re-measured after that change:
    51.8, 333, 1,252 MiB at 1024, 2048, 4096 and the 8192 row below), so it is above
    :func:`carving_bytes`:

    ====  =============  ============  ===========
    size  measured MiB   estimate MiB  ratio
    ====  =============  ============  ===========
    1024  50.9 - 52.2    56.5          1.08 - 1.11
    2048  355 - 358      372           1.04 - 1.05
    4096  1,248 - 1,252  1,419         1.13 - 1.14
    8192  4,943 - 4,947  5,178         1.05
    ====  =============  ============  ===========

    Parameters
    ----------
    size : int
        The height fields' side, texels.
    n_fields : int
        Height fields carved (scaled as :func:`carving_bytes` shares its bytes).

    Returns
    -------
    int
    """
    S = int(size)
    two = 1.08 * (64.2156 * S * S + 101_888 * S - 111.383 * 2**20)
    return max(int(two * (24 * int(n_fields) + 88) / 136), 16 << 20)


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
    """Peak bytes of ``export`` at texture side ``size``: carving, then baking the maps.

    Measured (``benchmarks/bench_estimates.py table``: ``skinwrinkles export hand
    --size S --frames 1``, peak RSS under ``/usr/bin/time -v`` less the same
    command's peak at 64 x 64), a line ``123.7 bytes a texel - 21 MiB``: the peak is
    the baking's (the combined height, the float64 normal map, the 16- and 8-bit maps
    and the base colour), no longer the carving's (:func:`carving_bytes`, 31 bytes a
    texel since the carving is compact). The estimate is that line with an 8 % margin
    (at least 16 MiB), scaled by the fields as :func:`carving_bytes` was:

    ====  ============  ============  ===========
    size  measured MiB  estimate MiB  ratio
    ====  ============  ============  ===========
    1024  94.7          110.9         1.17
    2048  473.2         511.7         1.08
    4096  1,958.2       2,115.2       1.08
    8192  7,895.9       8,527.5       1.08
    ====  ============  ============  ===========

    Parameters
    ----------
    size : int
        The texture side, texels.
    n_fields : int
        Height fields carved.

    Returns
    -------
    int
    """
    texels = int(size) * int(size)
    two = 1.08 * (123.7 * texels - 21 * 2**20)
    return max(int(two * (24 * int(n_fields) + 88) / 136), 16 << 20)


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



def mapping_bytes(n_faces: int) -> int:
    """Peak bytes of mapping a mesh of ``n_faces`` triangles to texture space (``map``).

    A model fitted to ``skinwrinkles map`` of the bundled face subdivided 1 to 4 times
    (``benchmarks/bench_estimates.py table``: peak RSS under ``/usr/bin/time -v`` less
    the same command's peak for the bundled face itself), with a 10 % margin: the
    sparse solve's fill grows as n log n, so
    ``1.1 * (159 n log2 n - 1472 n + 11.5 MiB)`` (at least 11.5 MiB):

    =========  =============  ============  ===========
    triangles  measured MiB   estimate MiB  ratio
    =========  =============  ============  ===========
    16,080     22.0 - 23      25.3          1.10 - 1.15
    64,320     75.9 - 77      84.7          1.10 - 1.12
    257,280    333 - 352      387           1.10 - 1.16
    1,029,120  1,684 - 1,691  1,853         1.10
    =========  =============  ============  ===========

    Parameters
    ----------
    n_faces : int
        Triangles of the mesh.

    Returns
    -------
    int
    """
    n = max(int(n_faces), 1)
    return int(1.1 * max(159.07 * n * math.log2(n) - 1472.4 * n + 11.49 * 2**20, 0.0))


def obj_load_bytes(nbytes: int) -> int:
    """Peak bytes of loading a text OBJ of ``nbytes`` bytes (``io.meshes.load_mesh``).

    A power law fitted to ``load_mesh`` of the bundled face subdivided 1 to 4 times
    (``benchmarks/bench_estimates.py table``: peak RSS under ``/usr/bin/time -v`` less
    that of the imports alone), with a 10 % margin, ``1.1 * 7.66 MiB * (file
    MiB)^0.939``; past the largest file measured (69.3 MiB) it grows linearly
    from there (6.5 bytes a byte), so it errs above rather than extrapolating
    the law:

    ========  =============  ============  ===========
    file MiB  measured MiB   estimate MiB  ratio
    ========  =============  ============  ===========
    0.88      6.8 - 7.1      7.5           1.05 - 1.10
    3.84      27.2 - 27.4    29.8          1.09 - 1.10
    16.25     104.1 - 104.5  115.5         1.11
    69.3      412            451           1.10
    ========  =============  ============  ===========

    Parameters
    ----------
    nbytes : int
        The file's size.

    Returns
    -------
    int
    """
    mib = max(int(nbytes), 1) / 2**20
    law = 1.1 * 7.662 * min(mib, _OBJ_LARGEST) ** 0.939
    return int((law + law / _OBJ_LARGEST * max(mib - _OBJ_LARGEST, 0.0)) * 2**20)


_OBJ_LARGEST = 69.3   # MiB: the largest OBJ measured
