"""Refusing up front what would not fit in memory.

Large requests (an 8192 x 8192 height field, a mesh refined to millions of
triangles) are estimated before anything is allocated and refused with a
:class:`~skinwrinkles.core.errors.ResourceError` giving the estimate, so a run never
dies half-way for lack of memory.
"""

from __future__ import annotations

import os

from skinwrinkles.core.errors import ResourceError

__all__ = ["available_memory", "require_memory", "carving_bytes"]

# keep this much for the interpreter, libraries and everything else
_RESERVE = 1 << 30


def available_memory() -> int:
    """Bytes of memory available now (MemAvailable, or the cgroup limit if lower)."""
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
    return int(avail)


def carving_bytes(size: int, n_fields: int = 2) -> int:
    """Peak bytes of carving ``n_fields`` height fields of ``size`` x ``size`` and writing them.

    Measured (``benchmarks/bench_scale.py``, tracemalloc and peak RSS of
    ``skinwrinkles fine`` at 1024 and 2048): about 26 bytes per texel and field
    (the height as float64, occupancy, furrow ids, mask and the kept results)
    and about 96 shared (triangle ids, the superimposed height, the normal map
    with its float64 temporaries, and the 16-bit PNG encoding), 148 in all for
    two fields; the figures here carry a 10 % margin.
    """
    texels = int(size) * int(size)
    return texels * (28 * int(n_fields) + 104)


def require_memory(nbytes: int, what: str, file: str | None = None,
                   place: str | None = None, fix: str | None = None) -> None:
    """Raise :class:`ResourceError` if ``nbytes`` (plus a reserve) is not available."""
    avail = available_memory()
    if nbytes + _RESERVE > avail:
        need = f"{nbytes / 2**30:.1f} GiB" if nbytes >= 2**30 / 10 else \
            f"{max(nbytes / 2**20, 0.1):.1f} MiB (and {_RESERVE / 2**30:.0f} GiB kept free)"
        raise ResourceError(
            f"{what} would need about {need} but only {avail / 2**30:.1f} GiB is available",
            file=file, place=place, fix=fix or "ask for a smaller size")
