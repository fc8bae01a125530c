"""Writing results without ever leaving a half-written file.

Every file goes to a temporary name beside its destination and is renamed
when complete (:func:`atomic_path`). A command's whole output folder is written
through :class:`OutputDir`, a contract:

* **Only inside the folder, only its own files.** Files are staged in a hidden
  folder inside ``--out`` and moved into place when the command succeeds. A
  command writes only names it owns (its ``owns`` patterns), never over a file
  another command's run wrote there, a file no run wrote (the user's), or one
  of its inputs: each is refused with one line, nothing moved. ``/`` and a
  home folder itself are refused as ``--out``.
* **The manifest is checked before use.** ``.skinwrinkles-manifest.json``
  lists, per command, the files its last run wrote; a rerun removes those it
  did not write again. Every name is verified first (relative, inside the
  folder through no symbolic link, a regular file, one the command could have
  written); anything else is ignored and reported as a warning, so a planted
  manifest cannot delete anything, least of all outside the folder.
* **Commits are atomic.** Under an exclusive lock on the folder, the new
  manifest is staged, then a journal (``.skinwrinkles-journal.json``) naming
  the moves and removals is written in one rename; only then are files moved.
  A run killed at any instant leaves the old set (no journal yet) or a journal
  that the next run (or :func:`repair`) completes: the new set. A disk that
  fills up can only do so before the journal exists, so "nothing moved" is
  true. Signals while waiting for the lock end the wait (exit 130); during the
  moves they are held until the folder is consistent.

Images: PNGs (8- and 16-bit, greyscale or RGB; Pillow writes no 16-bit RGB)
through ``pypng``, float images to OpenEXR through the ``OpenEXR`` bindings;
both give the same bytes for the same image.
"""

from __future__ import annotations

import contextlib
import fnmatch
import io
import json
import logging
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import OpenEXR
import png
from numba import njit

from skinwrinkles.core.checks import check_image

__all__ = ["atomic_path", "OutputDir", "save_png16", "save_png8", "save_png_rows",
           "save_png_variants", "save_json", "save_exr", "exr_bytes", "png_bytes", "to_uint16", "to_uint8", "read_manifest",
           "repair", "check_out_root", "MANIFEST", "JOURNAL"]

log = logging.getLogger(__name__)

MANIFEST = ".skinwrinkles-manifest.json"
"""The file, in each output folder, listing per command the files its last run wrote."""
JOURNAL = ".skinwrinkles-journal.json"
"""The file a commit writes before it moves anything; present only while committing."""
LOCK_TIMEOUT_S = 120.0
"""How long a run waits for another run's commit into the same folder."""


@contextlib.contextmanager
def atomic_path(dest: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``dest``; rename it to ``dest`` on success.

    Parameters
    ----------
    dest : str or PathLike
        The file to write; its folder is made if missing.

    Returns
    -------
    context manager of Path
        Yields the temporary file's path (``.NAME.XXXX.part.EXT``), removed on failure.
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".part" + dest.suffix,
                               dir=dest.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, dest)
    finally:
        if tmp.exists():
            tmp.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def to_uint16(img: np.ndarray) -> np.ndarray:
    """Values in [0, 1] to uint16, clipped and rounded.

    Parameters
    ----------
    img : ndarray
        Any shape, float values (NaN is not checked here).

    Returns
    -------
    ndarray of uint16
        ``round(clip(img, 0, 1) * 65535)``, the same shape.
    """
    return np.round(np.clip(np.asarray(img, dtype=np.float64), 0.0, 1.0) * 65535.0).astype(np.uint16)


def to_uint8(img: np.ndarray) -> np.ndarray:
    """Values in [0, 1] to uint8, clipped and rounded.

    Parameters
    ----------
    img : ndarray
        Any shape, float values.

    Returns
    -------
    ndarray of uint8
        ``round(clip(img, 0, 1) * 255)``, the same shape.
    """
    return np.round(np.clip(np.asarray(img, dtype=np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


PNG_COMPRESSION = 6
"""zlib level of every PNG of at most :data:`PNG_FAST_TEXELS` texels (the same bytes for
the same image)."""

PNG_FAST_TEXELS = 2048 * 2048
"""Images of more texels than this are deflated with ISA-L's level 1 (``isal``), about ten
times faster than zlib's level 6 and as small within a few per cent: film-size maps
(4K to 16K) would otherwise spend most of their time in zlib. Its bytes are the same
run after run (and on every x86-64 with SSE4.2); smaller images keep zlib's bytes."""


@njit(cache=True, nogil=True)
def _pack_rows(a, top, wide, out):
    """Rows of ``a`` (k, n) as PNG scanlines into ``out`` (k, 1 + n * (2 if wide else 1)):
    a filter byte 0, then ``round(clip(a, 0, 1) * top)`` per sample (half to even, as
    np.round, in float64 whatever ``a``'s float type), big-endian when ``wide``.
    Returns whether every sample is finite."""
    k, n = a.shape
    finite = True
    for i in range(k):
        out[i, 0] = 0
        for j in range(n):
            v = np.float64(a[i, j])
            if not np.isfinite(v):
                finite = False
            if v < 0.0:
                v = 0.0
            elif v > 1.0:
                v = 1.0
            q = np.uint16(np.rint(v * top))
            if wide:
                out[i, 1 + 2 * j] = np.uint8(q >> 8)
                out[i, 2 + 2 * j] = np.uint8(q & 0xFF)
            else:
                out[i, 1 + j] = np.uint8(q)
    return finite


class _PngEncoder:
    """pypng's ``write_packed`` pushed strip by strip: rows with filter type 0, IDAT
    chunks of about ``writer.chunk_limit`` bytes (the same chunks, so the same bytes),
    with the deflater chosen by :data:`PNG_FAST_TEXELS`."""

    def __init__(self, fh, writer: "png.Writer", texels: int) -> None:
        if texels > PNG_FAST_TEXELS:
            from isal import isal_zlib
            self._compressor = isal_zlib.compressobj(1)
        else:
            import zlib
            self._compressor = zlib.compressobj(PNG_COMPRESSION)
        self._fh, self._limit = fh, writer.chunk_limit
        writer.write_preamble(fh)
        self._data = bytearray()

    def write(self, lines: np.ndarray) -> None:
        """Add scanlines (k, 1 + row bytes) uint8, each with its filter byte."""
        k, length = lines.shape
        flat = memoryview(np.ascontiguousarray(lines)).cast("B")
        i = 0
        while i < k:
            # as many rows as pypng adds before its length first exceeds the limit
            r = min(k - i, (self._limit - len(self._data)) // length + 1)
            self._data += flat[i * length:(i + r) * length]
            i += r
            if len(self._data) > self._limit:
                compressed = self._compressor.compress(self._data)
                if len(compressed):
                    png.write_chunk(self._fh, b"IDAT", compressed)
                self._data = bytearray()

    def close(self) -> None:
        """Flush the deflater and end the file."""
        compressed = self._compressor.compress(bytes(self._data))
        flushed = self._compressor.flush()
        if len(compressed) or len(flushed):
            png.write_chunk(self._fh, b"IDAT", compressed + flushed)
        png.write_chunk(self._fh, b"IEND")


def _scanlines(a: np.ndarray, bits: int) -> tuple[np.ndarray, bool]:
    """A strip (k, W, C) as PNG scanlines of ``bits`` bits, and whether it was finite
    (floats are quantized as :func:`to_uint16` / :func:`to_uint8`; integers of the
    file's type are taken as they are)."""
    k = a.shape[0]
    n = a.shape[1] * a.shape[2]
    wide = bits == 16
    out = np.empty((k, 1 + n * (2 if wide else 1)), np.uint8)
    if a.dtype == (np.uint16 if wide else np.uint8):
        out[:, 0] = 0
        out[:, 1:] = a.astype(">u2" if wide else np.uint8).reshape(k, -1).view(np.uint8)
        return out, True
    if a.dtype.kind != "f":
        a = a.astype(np.float64)
    finite = _pack_rows(np.ascontiguousarray(a).reshape(k, n), 65535.0 if wide else 255.0,
                        wide, out)
    return out, bool(finite)


def png_bytes(a: np.ndarray) -> bytes:
    """Encode a uint8 or uint16 (H, W), (H, W, 2), (H, W, 3) or (H, W, 4) array as PNG (pypng).

    Parameters
    ----------
    a : ndarray of uint8 or uint16
        Grey, grey + alpha, RGB or RGBA; uint16 gives a 16-bit PNG.

    Returns
    -------
    bytes
        The PNG file, row 0 at the top.
    """
    a = np.ascontiguousarray(a)
    if a.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"png_bytes takes uint8 or uint16, got {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    if c not in (1, 2, 3, 4) or h == 0 or w == 0:
        raise ValueError(f"png_bytes takes (H, W) or (H, W, 1-4) of positive size, got {a.shape}")
    writer = png.Writer(width=w, height=h, greyscale=c <= 2, alpha=c in (2, 4),
                        bitdepth=16 if a.dtype == np.uint16 else 8,
                        compression=PNG_COMPRESSION)
    lines, _ = _scanlines(a, 16 if a.dtype == np.uint16 else 8)
    buf = io.BytesIO()
    enc = _PngEncoder(buf, writer, h * w)
    enc.write(lines)
    enc.close()
    return buf.getvalue()


_COMMIT_LOCK = threading.Lock()
# (atomic_path reads the umask by setting it: writers in threads commit one at a time)

_STRIP_BYTES = 1 << 22
"""About how many bytes of float64 a strip of rows of an image holds while it is written."""


def _strips_of(img: np.ndarray) -> Iterator[np.ndarray]:
    h = img.shape[0]
    step = max(1, _STRIP_BYTES // max(1, 8 * img[0].size))
    for r0 in range(0, h, step):
        yield img[r0:r0 + step]


def save_png_rows(path: str | os.PathLike, shape: tuple, strips, bits: int = 16) -> Path:
    """Save an image given as strips of rows as a PNG, streaming, atomically.

    The whole image is never held: each strip is converted and compressed as it
    comes (pypng takes the rows one by one), so an image of any size is written in
    the memory of one strip. The bytes are those :func:`save_png16` /
    :func:`save_png8` write for the whole image. Safe to call from several threads
    at once (zlib compresses without the GIL).

    Parameters
    ----------
    path : str or PathLike
        The file to write (replaced as one step: never half written).
    shape : tuple of int
        (H, W) or (H, W, C) with C in 1..4: the whole image's shape.
    strips : iterable of ndarray
        Consecutive strips of rows, top first, each (k, W) or (k, W, C): floats
        in [0, 1] (clipped, rounded), or already uint16 (``bits=16``) or uint8
        (``bits=8``); their rows add up to H.
    bits : {8, 16}
        Bits a sample.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN (16 bits), a strip of the wrong width or channels, or rows
        that do not add up to H.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "a.png"
    >>> img = np.linspace(0, 1, 12).reshape(3, 4)
    >>> _ = save_png_rows(f, img.shape, [img[:2], img[2:]])
    >>> f.read_bytes() == png_bytes(to_uint16(img))
    True
    """
    return save_png_variants([(path, bits)], shape, strips)[0]


def save_png_variants(targets, shape: tuple, strips) -> list[Path]:
    """Save one image given as strips of rows as several PNGs at once, streaming, atomically.

    Each strip is made once and written to every target (a 16-bit map and its
    8-bit preview, say), so a costly image is computed once. Each file's bytes
    are those :func:`save_png_rows` writes for it alone.

    Parameters
    ----------
    targets : sequence of (path, bits)
        The files to write (each replaced as one step, never half written) and
        their bits a sample, 8 or 16.
    shape : tuple of int
        (H, W) or (H, W, C) with C in 1..4: the whole image's shape.
    strips : iterable of ndarray
        As for :func:`save_png_rows` (integers must be of every target's type).

    Returns
    -------
    list of Path
        The targets' paths.

    Raises
    ------
    ArgumentError
        (a ValueError) as :func:`save_png_rows`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> img = np.linspace(0, 1, 12).reshape(3, 4)
    >>> _ = save_png_variants([(d / "a.png", 16), (d / "b.png", 8)], img.shape, [img])
    >>> (d / "b.png").read_bytes() == png_bytes(to_uint8(img))
    True
    """
    from skinwrinkles.core.errors import ArgumentError
    targets = [(Path(p), int(b) if isinstance(b, (int, np.integer)) else b) for p, b in targets]
    for _, bits in targets:
        if bits not in (8, 16):
            raise ArgumentError(f"bits must be 8 or 16, got {bits!r}", place="bits",
                                fix="give 8 or 16")
    h, w = int(shape[0]), int(shape[1])
    c = int(shape[2]) if len(shape) == 3 else 1
    if len(shape) not in (2, 3) or c not in (1, 2, 3, 4) or h <= 0 or w <= 0:
        raise ArgumentError(f"expected an image shape (H, W) or (H, W, 1-4), got {tuple(shape)}",
                            place="shape", fix="give the whole image's shape")
    with contextlib.ExitStack() as stack:
        encoders = []
        for path, bits in targets:
            tmp = stack.enter_context(atomic_path(path))
            fh = stack.enter_context(open(tmp, "wb"))
            writer = png.Writer(width=w, height=h, greyscale=c <= 2, alpha=c in (2, 4),
                                bitdepth=bits, compression=PNG_COMPRESSION)
            encoders.append((fh, _PngEncoder(fh, writer, h * w), bits))
        seen = 0
        for strip in strips:
            a = np.asarray(strip)
            if a.ndim == 2 and c == 1:
                a = a[:, :, None]
            if a.ndim != 3 or a.shape[1:] != (w, c):
                raise ArgumentError(f"a strip of shape {a.shape} in an image of shape "
                                    f"{tuple(shape)}", place="strips",
                                    fix="give strips (k, W) or (k, W, C) of the image")
            seen += len(a)
            if seen > h:
                break
            for _, enc, bits in encoders:
                lines, finite = _scanlines(a, bits)
                if bits == 16 and not finite:
                    raise ArgumentError("the image contains NaN or infinity", place="img",
                                        fix="give finite values in [0, 1]")
                enc.write(lines)
        if seen != h:
            raise ArgumentError(f"the strips hold {seen} rows, the image {h}", place="strips",
                                fix="give strips that add up to the image's height")
        for fh, enc, _ in encoders:
            enc.close()
            fh.close()
        with _COMMIT_LOCK:
            stack.close()
    return [p for p, _ in targets]


def save_png16(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save an image as a 16-bit PNG, atomically.

    Written in strips of rows (:func:`save_png_rows`): no 16-bit or float64 copy
    of the whole image is made.

    Parameters
    ----------
    path : str or PathLike
        The file to write (replaced as one step: never half written).
    img : (H, W) or (H, W, 3) or (H, W, 4) float ndarray
        Values in [0, 1] (clipped), greyscale, RGB or RGBA; row 0 is the top.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ArgumentError
        (a ValueError) for NaN or an array that is not an image.
    """
    img = check_image(img)
    return save_png_rows(path, img.shape, _strips_of(img), 16)


def save_png8(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` (floats in [0, 1] or uint8) as an 8-bit PNG, atomically.

    Written in strips of rows (:func:`save_png_rows`).

    Parameters
    ----------
    path : str or PathLike
        The file to write.
    img : (H, W), (H, W, 3) or (H, W, 4) ndarray
        Floats in [0, 1] (clipped) or uint8; row 0 is the top.

    Returns
    -------
    Path
        ``path``.
    """
    img = np.asarray(img)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    return save_png_rows(path, img.shape, _strips_of(img), 8)


def _exr_file(img: np.ndarray) -> "OpenEXR.File":
    a = np.ascontiguousarray(img, dtype=np.float32)
    if a.ndim == 2:
        chans = {"Y": a}
    elif a.ndim == 3 and a.shape[2] in (3, 4):
        chans = {"RGB" if a.shape[2] == 3 else "RGBA": a}
    else:
        raise ValueError(f"an EXR image is (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    header = {"compression": OpenEXR.NO_COMPRESSION, "type": OpenEXR.scanlineimage}
    return OpenEXR.File(header, chans)


def exr_bytes(img: np.ndarray) -> bytes:
    """An image as an uncompressed scan-line OpenEXR file of 32-bit floats (OpenEXR).

    (H, W) becomes channel Y, (H, W, 3) channels R, G, B (and A for 4).

    Parameters
    ----------
    img : ndarray
        (H, W), (H, W, 3) or (H, W, 4); stored as float32.

    Returns
    -------
    bytes
        The whole file.
    """
    fd, tmp = tempfile.mkstemp(suffix=".exr")
    os.close(fd)
    try:
        _exr_file(img).write(tmp)
        return Path(tmp).read_bytes()
    finally:
        os.unlink(tmp)


def save_exr(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` as a 32-bit float OpenEXR file (:func:`exr_bytes`), atomically.

    Parameters
    ----------
    path : str or PathLike
        The file to write.
    img : (H, W), (H, W, 3) or (H, W, 4) ndarray
        Stored as float32 (channels Y, RGB or RGBA).

    Returns
    -------
    Path
        ``path``.
    """
    f = _exr_file(img)
    with atomic_path(path) as tmp:
        f.write(str(tmp))
    return Path(path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return x


def save_json(path: str | os.PathLike, obj: Any) -> Path:
    """Save ``obj`` as indented, key-sorted JSON, atomically.

    Parameters
    ----------
    path : str or PathLike
        The file to write.
    obj : object
        Tables, lists, numbers, strings; numpy scalars and arrays and Paths are
        converted.

    Returns
    -------
    Path
        ``path``.
    """
    text = json.dumps(_jsonable(obj), indent=2, sort_keys=True) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def _usage(problem: str, file: str | os.PathLike | None, fix: str) -> Exception:
    from skinwrinkles.core.errors import UsageError
    return UsageError(problem, file=None if file is None else str(file), fix=fix)


_RESERVED = (MANIFEST, JOURNAL)


def _bad_name(name: Any) -> str | None:
    """Why ``name`` cannot be a file of an output folder, or None when its shape is fine."""
    if not isinstance(name, str):
        return f"not a file name ({type(name).__name__})"
    if not name or len(name) > 1024 or "\0" in name or "\\" in name:
        return "not a file name"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "an absolute path"
    parts = name.split("/")
    if any(p in ("", ".", "..") for p in parts):
        return "outside the folder" if ".." in parts else "not a plain relative path"
    if parts[0] in _RESERVED or parts[0].startswith((".staging-", MANIFEST, JOURNAL)) \
            or any(".part" in p for p in parts):
        return "a name the folder keeps for itself"
    return None


def _matches(name: str, owns: tuple[str, ...] | None) -> bool:
    return owns is None or any(fnmatch.fnmatchcase(name, pat) for pat in owns)


def _in_the_way(root: Path, name: str) -> str | None:
    """Why ``root/name`` cannot be written as a plain file (a folder or link in the way)."""
    p = root
    parts = name.split("/")
    for part in parts[:-1]:
        p = p / part
        if p.is_symlink():
            return f"{p} is a symbolic link where a folder of the output is written"
        if p.exists() and not p.is_dir():
            return f"{p} is a file where a folder of the output is written"
    p = p / parts[-1]
    if p.is_symlink():
        return None if not p.is_dir() else f"{p} is a link to a folder where a file is written"
    if p.exists() and not p.is_file():
        return f"{p} is a folder (or not a plain file) where a file is written"
    return None


def _removable(root: Path, name: str) -> bool:
    """``root/name`` is a regular file reached through real folders only (no links)."""
    p = root
    for part in name.split("/")[:-1]:
        p = p / part
        if p.is_symlink() or not p.is_dir():
            return False
    p = p / name.split("/")[-1]
    return p.is_file() and not p.is_symlink()


def read_manifest(root: str | os.PathLike, command: str | None = None,
                  owns: tuple[str, ...] | None = None) -> tuple[dict[str, list[str]], list[str]]:
    """The output folder's manifest, verified: (entries kept, what was ignored and why).

    Parameters
    ----------
    root : str or PathLike
        The output folder.
    command : str, optional
        The command about to write; its entries must also match ``owns``.
    owns : tuple of str, optional
        Glob patterns of the names ``command`` writes (None: any name).

    Returns
    -------
    entries : dict of str to list of str
        Per command, the names that are relative, inside the folder, reached
        through no symbolic link and (for ``command``) ones it could have written.
    ignored : list of str
        One short note per entry (or whole manifest) that was ignored.
    """
    root = Path(root)
    path = root / MANIFEST
    ignored: list[str] = []
    if not path.exists() and not path.is_symlink():
        return {}, ignored
    if path.is_symlink() or not path.is_file():
        return {}, [f"{MANIFEST} is not a plain file (ignored)"]
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as e:
        return {}, [f"{MANIFEST} cannot be read ({type(e).__name__}; ignored)"]
    if not isinstance(data, dict):
        return {}, [f"{MANIFEST} is a {type(data).__name__}, not a table of commands (ignored)"]
    out: dict[str, list[str]] = {}
    for cmd, names in data.items():
        if not isinstance(names, list):
            ignored.append(f"'{cmd}': a {type(names).__name__}, not a list of files")
            continue
        kept: list[str] = []
        for name in names:
            why = _bad_name(name)
            if why is None and cmd == command and not _matches(name, owns):
                why = f"not a file '{command}' writes"
            if why is None and ((root / name).is_symlink() or _in_the_way(root, name)):
                why = "a symbolic link, reached through one, or not a file"
            if why is not None:
                ignored.append(f"{str(name)[:80]!r} ({why})")
            elif name not in kept:
                kept.append(name)
        out[str(cmd)] = kept
    return out, ignored


def check_out_root(root: str | os.PathLike) -> Path:
    """Refuse an output folder that is ``/``, a home folder itself, or not a folder.

    Parameters
    ----------
    root : str or PathLike
        The ``--out`` folder (it need not exist).

    Returns
    -------
    Path
        ``root``.

    Raises
    ------
    UsageError
        (exit 2) naming the folder and the fix.
    """
    root = Path(root)
    try:
        real = root.expanduser().resolve()
    except (OSError, RuntimeError):
        raise _usage("the output folder cannot be resolved", root,
                     "give --out a folder you can write to") from None
    homes = {Path("/root")}
    with contextlib.suppress(Exception):
        homes.add(Path.home().resolve())
    if real == Path(real.anchor) or real in homes or str(real.parent) in ("/home", "/Users"):
        raise _usage("refused as the output folder: it is the file system's root or a home "
                     "folder, whose other files a command must not touch", root,
                     "give --out a folder of its own, e.g. --out results")
    if root.exists() and not root.is_dir():
        raise _usage("the output path exists and is not a folder", root,
                     "give --out a folder name")
    return root


def _same_file(p: Path, inputs: list[Path]) -> Path | None:
    if not (p.exists() or p.is_symlink()):
        return None
    for q in inputs:
        with contextlib.suppress(OSError):
            if os.path.samefile(p, q) or p.resolve() == q:
                return q
    return None


def _names(stage: Path) -> list[str]:
    return sorted(p.relative_to(stage).as_posix() for p in stage.rglob("*")
                  if (p.is_file() or p.is_symlink()) and ".part" not in p.name)


class OutputDir:
    """A command's output folder, written as one transaction (see the module's contract).

    Use as a context manager; :meth:`path` gives where to write each file (in
    a staging folder). On success the files are moved into ``root``, and files
    that this command's previous run listed in its manifest but this run did
    not write are removed (their names are in :attr:`removed`). On an
    exception, KeyboardInterrupt included, the staging folder is deleted and
    ``root`` is untouched.

    Parameters
    ----------
    root : str or PathLike
        The output folder (``--out``).
    command : str
        The command writing it (its key in the manifest).
    owns : tuple of str, optional
        Glob patterns of every name the command may write (``"frame_*.png"``);
        None: any name. Manifest entries of this command that match none are
        ignored, and a staged name that matches none is a bug (ValueError).
    inputs : sequence of path, optional
        The command's input files: it refuses to write over (or remove) any.

    Examples
    --------
    >>> with OutputDir(tmp, "fine") as out:          # doctest: +SKIP
    ...     save_png16(out.path("height.png"), h)
    """

    def __init__(self, root: str | os.PathLike, command: str, *,
                 owns: tuple[str, ...] | list[str] | None = None,
                 inputs: Any = ()) -> None:
        self.root = Path(root)
        self.command = command
        self.owns = None if owns is None else tuple(owns)
        self.inputs = [Path(p).resolve() for p in inputs if p]
        self.written: list[str] = []
        self.removed: list[str] = []
        self.ignored: list[str] = []
        self._stage: Path | None = None
        self._created = False

    def check(self) -> "OutputDir":
        """Refuse, before any work, a folder this command must not write into.

        Returns
        -------
        OutputDir
            ``self``, so that ``out = OutputDir(...).check()`` reads as one step.

        Raises
        ------
        UsageError
            ``/`` or a home folder; a path that is a file; an input inside the
            folder under a name the command writes.
        """
        check_out_root(self.root)
        if self.root.is_dir():
            for q in self.inputs:
                try:
                    rel = q.relative_to(self.root.resolve()).as_posix()
                except (ValueError, OSError):
                    continue
                if _bad_name(rel) is None and _matches(rel, self.owns) and self.owns:
                    raise _usage(f"the output folder holds {rel}, an input of this "
                                 f"command, which '{self.command}' writes over", self.root,
                                 "give --out another folder")
        return self

    def __enter__(self) -> "OutputDir":
        self.check()
        self._created = not self.root.exists()
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            with _folder_lock(self.root, wait=False) as held:
                if held:
                    repair(self.root)
            _remove_dead_stages(self.root)
            # the pid in the name lets a later run clear what a killed (SIGKILL) run left
            self._stage = Path(tempfile.mkdtemp(prefix=f".staging-{os.getpid()}-",
                                                dir=self.root))
        except OSError as e:
            raise _usage(f"cannot write the output folder ({e.strerror or e})", self.root,
                         "give --out a folder you can write to") from None
        return self

    @property
    def folder(self) -> Path:
        """The staging folder itself, for code that writes several files into it."""
        assert self._stage is not None, "use OutputDir as a context manager"
        return self._stage

    def path(self, name: str) -> Path:
        """Where to write ``name`` now (in the staging folder).

        Parameters
        ----------
        name : str
            A relative name with ``/`` between folders, one the command owns.

        Returns
        -------
        Path
            The staged file's path; it moves to :meth:`final` on success.
        """
        assert self._stage is not None, "use OutputDir as a context manager"
        why = _bad_name(name)
        if why is not None or not _matches(name, self.owns):
            raise ValueError(f"'{self.command}' cannot write {name!r} into its output folder "
                             f"({why or 'not one of its files'})")
        p = self._stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def final(self, name: str) -> Path:
        """Where ``name`` will be once the command succeeds.

        Parameters
        ----------
        name : str
            A relative name, as given to :meth:`path`.

        Returns
        -------
        Path
            ``root / name``.
        """
        return self.root / name

    def __exit__(self, exc_type, exc, tb) -> bool:
        stage, self._stage = self._stage, None
        try:
            if exc_type is not None:
                return False
            # a signal while waiting for the lock ends the wait (nothing moved yet); once
            # held, Ctrl-C or SIGTERM would leave old and new mixed, so they wait for the end
            with _folder_lock(self.root):
                with _signals_deferred():
                    self._commit(stage)
            if self.ignored:
                log.warning(f"{self.root / MANIFEST}: ignored what no '{self.command}' run "
                            "could have written there (nothing outside the folder is touched): "
                            + ", ".join(self.ignored[:6])
                            + (" ..." if len(self.ignored) > 6 else ""))
            if self.removed:
                log.warning(f"{self.root}: removed {len(self.removed)} file(s) that an earlier "
                            f"'{self.command}' run wrote and this one did not: "
                            + ", ".join(self.removed[:8])
                            + (" ..." if len(self.removed) > 8 else ""))
            return False
        finally:
            if stage is not None:
                shutil.rmtree(stage, ignore_errors=True)
            if exc_type is not None and self._created:
                with contextlib.suppress(OSError):
                    self.root.rmdir()   # a folder this run made, if still empty

    def _commit(self, stage: Path) -> None:
        """Check, journal, move the staged files into place and drop this command's stale ones."""
        root = self.root
        repair(root)                 # a commit killed earlier is completed first
        files = _names(stage)
        for name in files:
            if _bad_name(name) is not None or not _matches(name, self.owns):
                raise ValueError(f"'{self.command}' staged {name!r}, not one of its files")
        entries, self.ignored = read_manifest(root, self.command, self.owns)
        mine = set(entries.get(self.command, []))
        others = {n: c for c, ns in entries.items() if c != self.command for n in ns}
        for name in files + [MANIFEST]:
            why = _in_the_way(root, name)
            if why is not None:
                raise _usage(f"{why}; nothing was written", root / name,
                             "remove or rename it, or give --out another folder")
            if name == MANIFEST:
                continue
            dest = root / name
            q = _same_file(dest, self.inputs)
            if q is not None:
                raise _usage(f"'{self.command}' would write over its input {q}; nothing was "
                             "written", root, "give --out another folder")
            if name in others and (dest.exists() or dest.is_symlink()):
                raise _usage(f"written by the '{others[name]}' run in this folder, which "
                             f"'{self.command}' would overwrite; nothing was written", dest,
                             f"give --out a folder of its own, or remove the '{others[name]}' "
                             "files first")
            if name not in mine and (dest.exists() or dest.is_symlink()):
                raise _usage(f"already there, and no '{self.command}' run wrote it; "
                             "nothing was written", dest,
                             "move that file away, or give --out another folder")
        stale = [n for n in sorted(mine - set(files)) if n not in others
                 and _removable(root, n) and _same_file(root / n, self.inputs) is None]
        entries[self.command] = files
        save_json(stage / MANIFEST, entries)
        save_json(root / JOURNAL, {"stage": stage.name, "command": self.command,
                                   "moves": files + [MANIFEST], "remove": stale})
        _play(root, stage, files + [MANIFEST], stale, self.removed)
        (root / JOURNAL).unlink()
        self.written = files


def _play(root: Path, stage: Path, moves: list[str], remove: list[str],
          removed: list[str]) -> None:
    """Do (or finish) a journaled commit: every move whose file is still staged, then removals."""
    for name in moves:
        src = stage / name
        if src.exists() or src.is_symlink():
            dest = root / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dest)
    for name in remove:
        p = root / name
        if _removable(root, name):
            p.unlink()
            removed.append(name)


def repair(root: str | os.PathLike) -> list[str]:
    """Complete a commit into ``root`` that was killed part-way (its journal is there).

    Call it holding the folder's lock (an :class:`OutputDir` does, before it
    commits). A journal whose names are not those of a commit is ignored,
    reported, and removed; nothing outside the folder is ever touched.

    Parameters
    ----------
    root : str or PathLike
        The output folder.

    Returns
    -------
    list of str
        The names moved or removed to complete the commit (empty if none was pending).
    """
    root = Path(root)
    journal = root / JOURNAL
    for tmp in root.glob(f".{JOURNAL}.*"):      # a journal half written: the commit never began
        with contextlib.suppress(OSError):
            tmp.unlink()
    if not (journal.exists() or journal.is_symlink()):
        return []
    why = None
    data: Any = None
    if journal.is_symlink() or not journal.is_file():
        why = "not a plain file"
    else:
        try:
            data = json.loads(journal.read_text())
        except (OSError, ValueError, RecursionError):
            why = "not readable"
    if why is None:
        ok = (isinstance(data, dict) and isinstance(data.get("stage"), str)
              and isinstance(data.get("moves"), list) and isinstance(data.get("remove"), list))
        stage = root / data["stage"] if ok else root
        if not ok or not data["stage"].startswith(".staging-") or "/" in data["stage"] \
                or stage.is_symlink() or not stage.is_dir():
            why = "not a journal of a commit into this folder"
        elif any(_bad_name(n) is not None for n in data["moves"] if n != MANIFEST) \
                or any(_bad_name(n) is not None for n in data["remove"]):
            why = "names outside the folder"
    if why is not None:
        log.warning(f"{journal}: ignored and removed ({why})")
        with contextlib.suppress(OSError):
            if journal.is_dir() and not journal.is_symlink():
                shutil.rmtree(journal)
            else:
                journal.unlink()
        return []
    done: list[str] = []
    moves = [n for n in data["moves"] if (stage / n).exists() or (stage / n).is_symlink()]
    moves = [n for n in moves if n == MANIFEST or _in_the_way(root, n) is None]
    _play(root, stage, moves, data["remove"], done)
    journal.unlink()
    shutil.rmtree(stage, ignore_errors=True)
    done = moves + done
    log.warning(f"{root}: completed the commit of an earlier '{data.get('command', '?')}' run "
                f"that was stopped part-way ({len(done)} file(s) moved or removed)")
    return done


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block is done, then act on them as before.

    Python runs signal handlers in the main thread whichever thread the kernel
    picked, so a signal mask would not do (numba and BLAS threads would take
    the signal); the handlers are swapped for one that only records it.
    """
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def hold(signum, frame):
        got.append(signum)

    old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            h = old[got[0]]
            if callable(h):
                h(got[0], None)
            elif h == signal.SIG_DFL:
                os.kill(os.getpid(), got[0])


@contextlib.contextmanager
def _folder_lock(root: Path, wait: bool = True) -> Iterator[bool]:
    """An exclusive lock on the folder ``root`` itself, where the system has flock.

    Waits (polling, so that Ctrl-C and SIGTERM end the wait at once) up to
    :data:`LOCK_TIMEOUT_S`, then refuses in one line; with ``wait=False``
    yields False at once when another run holds it.
    """
    try:
        import fcntl
        fd = os.open(root, os.O_RDONLY)
    except (ImportError, OSError):
        yield True
        return
    try:
        t0 = time.monotonic()
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not wait:
                    yield False
                    return
                if time.monotonic() - t0 > LOCK_TIMEOUT_S:
                    raise _usage(f"another run has been writing into this folder for over "
                                 f"{LOCK_TIMEOUT_S:g} s; nothing was written", root,
                                 "wait for it to finish, or give --out another folder") from None
                time.sleep(0.02)
        yield True
    finally:
        os.close(fd)   # releases the lock


def _remove_dead_stages(root: Path) -> None:
    """Remove staging folders of runs that were killed outright (their process is gone)."""
    if (root / JOURNAL).exists():
        return                 # a pending commit's staged files are still needed
    for p in root.glob(".staging-*"):
        parts = p.name.split("-")
        if len(parts) < 3 or not parts[1].isdigit() or p.is_symlink() or not p.is_dir():
            continue
        pid = int(parts[1])
        try:
            os.kill(pid, 0)
            continue          # still running: another run's staging folder
        except ProcessLookupError:
            pass
        except OSError:
            continue
        shutil.rmtree(p, ignore_errors=True)
