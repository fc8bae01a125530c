"""Writing results without ever leaving a half-written file.

Every file goes to a temporary name beside its destination and is renamed
when complete (:func:`atomic_path`). A command's whole output folder is written
through :class:`OutputDir`: files are staged in a hidden folder inside the
destination and moved into place only when the command succeeds, so a run
stopped by Ctrl-C or SIGTERM leaves the folder as it was; and files that an
earlier run of the same command wrote but this run did not are removed (and
listed) so old and new results never mix silently.

Images: PNGs (8- and 16-bit, greyscale or RGB; Pillow writes no 16-bit RGB)
through ``pypng``, float images to OpenEXR through the ``OpenEXR`` bindings;
both give the same bytes for the same image.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import OpenEXR
import png

from skinwrinkles.core.checks import check_image

__all__ = ["atomic_path", "OutputDir", "save_png16", "save_png8", "save_json",
           "save_exr", "exr_bytes", "png_bytes", "to_uint16", "to_uint8"]

log = logging.getLogger(__name__)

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


PNG_COMPRESSION = 6
"""zlib level of every PNG written (the same bytes for the same image)."""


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
    # rows handed over already packed (big-endian samples), which pypng takes as they are
    rows = a.astype(">u2" if a.dtype == np.uint16 else np.uint8).reshape(h, -1).view(np.uint8)
    buf = io.BytesIO()
    writer.write_packed(buf, rows)
    return buf.getvalue()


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
    data = png_bytes(to_uint16(img))
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def save_png8(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` (floats in [0, 1] or uint8) as an 8-bit PNG, atomically."""
    img = np.asarray(img)
    data = png_bytes(img if img.dtype == np.uint8 else to_uint8(img))
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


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
    """
    fd, tmp = tempfile.mkstemp(suffix=".exr")
    os.close(fd)
    try:
        _exr_file(img).write(tmp)
        return Path(tmp).read_bytes()
    finally:
        os.unlink(tmp)


def save_exr(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Save ``img`` as a 32-bit float OpenEXR file (:func:`exr_bytes`), atomically."""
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
                log.warning(f"{self.root}: removed {len(self.removed)} file(s) that an earlier "
                            f"'{self.command}' run wrote and this one did not: "
                            + ", ".join(self.removed[:8])
                            + (" ..." if len(self.removed) > 8 else ""))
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
