"""Writing results without ever leaving a half-written file.

Every file goes to a temporary name beside its destination and is renamed
when complete (:func:`atomic_path`). A command's whole output folder is written
through :class:`OutputDir`: files are staged in a hidden folder inside the
destination and moved into place only when the command succeeds, so a run
stopped by Ctrl-C or SIGTERM leaves the folder as it was; and files that an
earlier run of the same command wrote but this run did not are removed (and
listed) so old and new results never mix silently.

16-bit images: Pillow writes 16-bit greyscale but not 16-bit RGB, so RGB
normal maps are encoded here with :mod:`zlib` following the PNG specification;
float images go to OpenEXR, encoded here too (imageio has no EXR backend
without an extra plugin).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import struct
import tempfile
import zlib
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from skinwrinkles.core.checks import check_image

__all__ = ["atomic_path", "OutputDir", "save_png16", "save_png8", "save_json",
           "save_exr", "exr_bytes", "to_uint16", "to_uint8"]

MANIFEST = ".skinwrinkles-manifest.json"


@contextlib.contextmanager
def atomic_path(dest: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``dest``; rename it to ``dest`` on success."""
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
    """Values in [0, 1] to uint16, clipped and rounded."""
    return np.round(np.clip(np.asarray(img, dtype=np.float64), 0.0, 1.0) * 65535.0).astype(np.uint16)


def to_uint8(img: np.ndarray) -> np.ndarray:
    """Values in [0, 1] to uint8, clipped and rounded."""
    return np.round(np.clip(np.asarray(img, dtype=np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


def _png_bytes(a: np.ndarray) -> bytes:
    """Encode a uint8 or uint16 (H, W), (H, W, 3) or (H, W, 4) array as PNG."""
    a = np.ascontiguousarray(a)
    if a.ndim == 2:
        a = a[:, :, None]
    h, w, c = a.shape
    color = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    depth = 16 if a.dtype == np.uint16 else 8
    rows = a.astype(">u2" if depth == 16 else np.uint8).reshape(h, -1).view(np.uint8)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows.reshape(h, -1)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(
            ">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr)
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def save_png16(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save an image as a 16-bit PNG, atomically.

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
    data = _png_bytes(to_uint16(img))
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def save_png8(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` (floats in [0, 1] or uint8) as an 8-bit PNG, atomically."""
    img = np.asarray(img)
    data = _png_bytes(img if img.dtype == np.uint8 else to_uint8(img))
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def exr_bytes(img: np.ndarray) -> bytes:
    """An image as an uncompressed scan-line OpenEXR file of 32-bit floats.

    (H, W) becomes channel Y, (H, W, 3) channels R, G, B (and A for 4).
    Encoded here, following the OpenEXR file layout, because imageio has no
    EXR backend without an extra plugin; the tests read it back through
    ffmpeg's EXR decoder.
    """
    a = np.asarray(img, dtype=np.float32)
    if a.ndim == 2:
        chans = {"Y": a}
    else:
        chans = {"R": a[..., 0], "G": a[..., 1], "B": a[..., 2]}
        if a.shape[2] == 4:
            chans["A"] = a[..., 3]
    names = sorted(chans)            # EXR stores channels in alphabetical order
    h, w = a.shape[:2]

    def attr(name: str, typ: str, data: bytes) -> bytes:
        return name.encode() + b"\0" + typ.encode() + b"\0" + struct.pack("<i", len(data)) + data
    # chlist: name, pixel type 2 (FLOAT), pLinear, 3 reserved bytes, x and y sampling
    chl = b"".join(n.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for n in names) + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    # magic, version 2 (single-part scan-line), the required attributes, 0 ends the header
    header = (b"\x76\x2f\x31\x01" + struct.pack("<i", 2)
              + attr("channels", "chlist", chl) + attr("compression", "compression", b"\0")
              + attr("dataWindow", "box2i", box) + attr("displayWindow", "box2i", box)
              + attr("lineOrder", "lineOrder", b"\0")
              + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
              + attr("screenWindowWidth", "float", struct.pack("<f", 1.0)) + b"\0")
    # no compression: one scan line per block (y, byte count, each channel's row),
    # preceded by the table of the blocks' file offsets
    line = 4 * w * len(names)
    first = len(header) + 8 * h
    offsets = np.arange(h, dtype="<u8") * (8 + line) + first
    rows = np.stack([chans[n].astype("<f4") for n in names], axis=1)   # (h, c, w)
    blocks = np.empty((h, 8 + line), np.uint8)
    blocks[:, :4] = np.arange(h, dtype="<i4").view(np.uint8).reshape(h, 4)
    blocks[:, 4:8] = np.full(h, line, "<i4").view(np.uint8).reshape(h, 4)
    blocks[:, 8:] = rows.reshape(h, -1).view(np.uint8)
    return header + offsets.tobytes() + blocks.tobytes()


def save_exr(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` as a 32-bit float OpenEXR file (:func:`exr_bytes`), atomically."""
    data = exr_bytes(img)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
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
    """Save ``obj`` as indented, key-sorted JSON, atomically."""
    text = json.dumps(_jsonable(obj), indent=2, sort_keys=True) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


class OutputDir:
    """A command's output folder, written as one transaction.

    Use as a context manager; :meth:`path` gives where to write each file (in
    a staging folder). On success the files are moved into ``root``, and files
    that this command's previous run listed in its manifest but this run did
    not write are removed (their names are in :attr:`removed`). On an
    exception, KeyboardInterrupt included, the staging folder is deleted and
    ``root`` is untouched.

    Examples
    --------
    >>> with OutputDir(tmp, "fine") as out:          # doctest: +SKIP
    ...     save_png16(out.path("height.png"), h)
    """

    def __init__(self, root: str | os.PathLike, command: str) -> None:
        self.root = Path(root)
        self.command = command
        self.written: list[str] = []
        self.removed: list[str] = []
        self._stage: Path | None = None

    def __enter__(self) -> "OutputDir":
        if self.root.exists() and not self.root.is_dir():
            from skinwrinkles.core.errors import UsageError
            raise UsageError("the output path exists and is not a folder", file=str(self.root),
                             fix="give --out a folder name")
        self._created = not self.root.exists()
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            _remove_dead_stages(self.root)
            # the pid in the name lets a later run clear what a killed (SIGKILL) run left
            self._stage = Path(tempfile.mkdtemp(prefix=f".staging-{os.getpid()}-",
                                                dir=self.root))
        except OSError as e:
            from skinwrinkles.core.errors import UsageError
            raise UsageError(f"cannot write the output folder ({e.strerror or e})",
                             file=str(self.root),
                             fix="give --out a folder you can write to") from None
        return self

    @property
    def folder(self) -> Path:
        """The staging folder itself, for code that writes several files into it."""
        assert self._stage is not None, "use OutputDir as a context manager"
        return self._stage

    def path(self, name: str) -> Path:
        """Where to write ``name`` (a relative path, sub-folders allowed)."""
        assert self._stage is not None, "use OutputDir as a context manager"
        p = self._stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def __exit__(self, exc_type, exc, tb) -> bool:
        stage, self._stage = self._stage, None
        try:
            if exc_type is not None:
                return False
            # Ctrl-C or SIGTERM now would leave old and new mixed; so would a second run
            # committing into the same folder at the same time (hence the lock)
            with _signals_deferred(), _folder_lock(self.root):
                self._commit(stage)
            if self.removed:
                import sys
                print(f"{self.root}: removed {len(self.removed)} file(s) that an earlier "
                      f"'{self.command}' run wrote and this one did not: "
                      + ", ".join(self.removed[:8]) + (" ..." if len(self.removed) > 8 else ""),
                      file=sys.stderr)
            return False
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            if exc_type is not None and self._created:
                with contextlib.suppress(OSError):
                    self.root.rmdir()   # a folder this run made, if still empty

    def _commit(self, stage: Path) -> None:
        """Move the staged files into place and drop this command's stale ones."""
        files = sorted(str(p.relative_to(stage)) for p in stage.rglob("*")
                       if p.is_file() and ".part" not in p.name)
        manifest = self.root / MANIFEST
        old: dict = {}
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
            except (OSError, ValueError):
                old = {}
        for name in files:
            dest = self.root / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / name, dest)
        stale = sorted(set(old.get(self.command, [])) - set(files))
        for name in stale:
            p = self.root / name
            if p.is_file():
                p.unlink()
                self.removed.append(name)
        old[self.command] = files
        save_json(manifest, old)
        self.written = files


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
def _folder_lock(root: Path) -> Iterator[None]:
    """An exclusive lock on the folder ``root`` itself, where the system has flock."""
    try:
        import fcntl
        fd = os.open(root, os.O_RDONLY)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)   # releases the lock


def _remove_dead_stages(root: Path) -> None:
    """Remove staging folders of runs that were killed outright (their process is gone)."""
    for p in root.glob(".staging-*"):
        parts = p.name.split("-")
        if len(parts) < 3 or not parts[1].isdigit() or not p.is_dir():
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
