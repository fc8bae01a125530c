"""Errors a user can cause, each rendered as one line with a non-zero exit code.

Every error names the file, the place in it and the fix, so that the command
line can print ``skinwrinkles: error: FILE: PLACE: PROBLEM (fix: FIX)`` and exit
with the class's code instead of a traceback.

Exit codes
----------
0   success
1   internal error (a bug: please report it, with the traceback)
2   bad command line or bad scene file (unknown key, wrong type, value out of range)
3   bad input data (missing, empty or malformed mesh, NaN coordinates, bad indices,
    degenerate triangles, a mapping that folds)
4   refused: the request would need more memory than this machine has, or ran out
    of it (MemoryError, ``ulimit -v``); the disk filled up, a file-size or open-file
    limit was reached; no usable OpenGL driver (nothing was moved into the output
    folder)
130 interrupted (Ctrl-C or SIGTERM); the output folder is left as it was

:func:`user_error` maps what is not a :class:`SkinwrinklesError` (RecursionError,
MemoryError, OSError by errno, GL errors) to one of these; the command line's
single handler uses it, so every user error is one line.

The errors about a bad value (:class:`UsageError`, :class:`SceneError`,
:class:`MeshError`, :class:`ArgumentError`) are also :class:`ValueError`, so a
library caller can catch the built-in exception.
"""

from __future__ import annotations


class SkinwrinklesError(Exception):
    """Base class of every error caused by the user's input.

    Parameters
    ----------
    problem : str
        What is wrong, in a few words.
    file : str, optional
        The file the problem is in.
    place : str, optional
        Where in the file: a line, a key (``fine.size``), a face or vertex index.
    fix : str, optional
        What to do about it.
    """

    exit_code = 1

    def __init__(self, problem: str, *, file: str | None = None,
                 place: str | None = None, fix: str | None = None) -> None:
        self.problem = problem
        self.file = None if file is None else str(file)
        self.place = place
        self.fix = fix
        super().__init__(self.line())

    def line(self) -> str:
        """The one-line message.

        Returns
        -------
        str
            ``FILE: PLACE: PROBLEM (fix: FIX)``, the parts that are set.
        """
        parts = [p for p in (self.file, self.place) if p]
        head = ": ".join(parts + [self.problem])
        return f"{head} (fix: {self.fix})" if self.fix else head


class UsageError(SkinwrinklesError, ValueError):
    """A bad command-line argument."""

    exit_code = 2


class SceneError(SkinwrinklesError, ValueError):
    """A scene file with an unknown key, a wrong type or a value out of range."""

    exit_code = 2


class MeshError(SkinwrinklesError, ValueError):
    """A mesh or other input data that cannot be used as it is."""

    exit_code = 3


class ArgumentError(MeshError):
    """A bad argument to a library function: wrong shape, NaN, out of range.

    Raised by the checks of :mod:`skinwrinkles.core.checks` at every public
    entry; ``place`` is the argument's name. Bad input data, as a
    :class:`MeshError` is (exit code 3), and a :class:`ValueError`.
    """


class MappingError(MeshError):
    """A texture-space map that is not one-to-one, or that cannot be computed."""


class ResourceError(SkinwrinklesError):
    """A request refused up front because it would not fit in memory."""

    exit_code = 4


EXIT_INTERRUPTED = 130


# ----------------------------------------------------------------------------- one line for all

_BIDI = set("\u061c\u200e\u200f\u2028\u2029\u202a\u202b\u202c\u202d\u202e"
            "\u2066\u2067\u2068\u2069")


def escape_controls(text: str, keep: str = "") -> str:
    """``text`` with control characters written as escapes (``\\x1b``, ``\\n``, ``\\u202e``).

    A scene name or a file name can hold terminal escape sequences, line breaks
    or bidirectional overrides; printed raw they would recolour the terminal,
    forge a second line or reorder the message.

    Parameters
    ----------
    text : str
        The message.
    keep : str, optional
        Control characters to leave as they are (stdout keeps ``"\\n\\t"``).

    Returns
    -------
    str
        The same text, printable on one line.
    """
    if text.isprintable() and not (_BIDI & set(text)):
        return text
    out = []
    for c in text:
        if c in keep or (c.isprintable() and c not in _BIDI):
            out.append(c)
        else:
            out.append(c.encode("unicode_escape").decode("ascii"))
    return "".join(out)


def check_regular_file(path, error: type = None, what: str = "file",
                       fix: str = "give the path of a file") -> None:
    """Refuse a path that is not a regular file, saying what it is instead.

    A folder, a named pipe (FIFO, which would block a reader forever), a
    device such as ``/dev/zero`` (endless) or a socket is named as what it is,
    not as a missing file; nothing is opened.

    Parameters
    ----------
    path : path-like
        The input file.
    error : type, optional
        The :class:`SkinwrinklesError` subclass to raise (default :class:`MeshError`).
    what : str
        What the file should be ("mesh file", "scene file"), for the message.
    fix : str
        The fix for a missing file.

    Returns
    -------
    None

    Raises
    ------
    SkinwrinklesError
        Of class ``error``: no such file, or a path that is not a regular file.
    """
    import os
    import stat
    error = MeshError if error is None else error
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error("no such file", file=str(path), fix=fix) from None
    except OSError as e:
        raise from_os_error(e, reading=True, file=str(path), code=error.exit_code) from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return
    kind = ("a folder" if stat.S_ISDIR(mode) else
            "a named pipe (FIFO)" if stat.S_ISFIFO(mode) else
            "a character device" if stat.S_ISCHR(mode) else
            "a block device" if stat.S_ISBLK(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
    raise error(f"this is {kind}, not a {what}", file=str(path),
                fix=f"give the path of a {what} (a regular file)")


class _Line(SkinwrinklesError):
    """A mapped error with the exit code it was given."""

    def __init__(self, code: int, problem: str, **kw) -> None:
        self.exit_code = code
        super().__init__(problem, **kw)


_READ_FUNCS = ("read", "load", "open_", "_check_obj", "_check_ply", "stat", "exists", "is_file")
_WRITE_FUNCS = ("write", "save", "mkdir", "rename", "replace", "commit", "copy", "touch",
                "__exit__", "__enter__", "atomic", "link", "unlink", "rmtree", "send")


def _direction(tb) -> str | None:
    """'read' or 'write' from the innermost Python function names of a traceback."""
    import traceback
    for fs in reversed(traceback.extract_tb(tb)):
        name = fs.name.lower()
        if any(w in name for w in _WRITE_FUNCS):
            return "write"
        if any(r in name for r in _READ_FUNCS):
            return "read"
    return None


def _file_of(e: BaseException) -> str | None:
    """The file an error is about: its filename, else a file object or path in the
    innermost frame that has one."""
    import io
    for name in ("filename", "filename2"):
        f = getattr(e, name, None)
        if f not in (None, ""):
            return f if isinstance(f, str) else str(f, "utf-8", "replace") \
                if isinstance(f, bytes) else str(f)
    frames = []
    tb = e.__traceback__
    while tb is not None:
        frames.append(tb.tb_frame)
        tb = tb.tb_next
    for fr in reversed(frames):
        loc = fr.f_locals
        for v in loc.values():
            if isinstance(v, io.IOBase) and isinstance(getattr(v, "name", None), str):
                return v.name
        for key in ("path", "tmp", "dest", "filename", "file", "fname"):
            v = loc.get(key)
            if isinstance(v, str) or type(v).__name__.endswith("Path"):
                return str(v)
    return None


def _limit(resource_name: str) -> str:
    try:
        import resource
        soft, _ = resource.getrlimit(getattr(resource, resource_name))
    except (ImportError, AttributeError, ValueError, OSError):
        return ""
    if soft == resource.RLIM_INFINITY:
        return ""
    return f"{soft / 2**30:.3g} GiB" if soft >= 2**20 else f"{soft} bytes"


def from_os_error(e: OSError, *, reading: bool | None = None, file: str | None = None,
                  code: int | None = None, out: str | None = None) -> SkinwrinklesError:
    """The one-line error of an :class:`OSError`, from its errno and its file.

    Parameters
    ----------
    e : OSError
        The error, with its traceback (read to tell reading from writing when
        ``reading`` is None, and to find the file when the error names none).
    reading : bool, optional
        True when the file was being read (an input), False when written.
    file : str, optional
        The file, when the caller knows it better than ``e.filename``.
    code : int, optional
        The exit code for a read error (default 3, input data; 2 for a scene).
    out : str, optional
        The command's output folder, named when nothing else is.

    Returns
    -------
    SkinwrinklesError
        Its ``exit_code``: 2 for a path or folder the command line got wrong
        (name too long, a folder or file in the way, permission, read-only),
        3 for an input that cannot be read, 4 for a full disk, a file-size or
        open-file limit, or no memory.
    """
    import errno
    import os
    f = file or _file_of(e) or out
    if reading is None and out and f and _in_output(str(f), str(out)):
        reading = False
    if out and f and not reading:
        f = _final_name(str(f), str(out))
    if reading is None:
        d = _direction(e.__traceback__)
        reading = (d == "read") if d else (f is not None and os.path.isfile(f)
                                           and e.errno not in _WRITE_ONLY)
    if e.errno in _WRITE_ONLY:
        reading = False
    verb = "read" if reading else "write"
    rcode = 3 if code is None else code
    why = (e.strerror or str(e) or type(e).__name__).rstrip(".")
    en = e.errno
    if en == errno.ENOENT:
        return _Line(rcode if reading else 2, f"no such file or folder (cannot {verb})", file=f,
                     fix="check the path" if reading else "create the folder above it first")
    if en in (errno.EACCES, errno.EPERM):
        return _Line(rcode if reading else 2, f"cannot {verb} (permission denied)", file=f,
                     fix="make it readable (chmod +r) or run as its owner" if reading else
                     "give --out a folder you can write to")
    if en in (errno.ENOSPC, errno.EDQUOT):
        return _Line(4, f"cannot write: the disk is full ({why})", file=f,
                     fix="free some space or give --out a folder on another disk")
    if en == errno.EFBIG:
        lim = _limit("RLIMIT_FSIZE")
        return _Line(4, "cannot write: the file is larger than this process may write"
                     + (f" (file-size limit {lim})" if lim else f" ({why})"), file=f,
                     fix="raise the limit (ulimit -f unlimited) or ask for less output "
                         "(smaller --size or fewer --frames)")
    if en == errno.EROFS:
        return _Line(2, "cannot write: the file system is read-only", file=f,
                     fix="give --out a folder on a writable disk")
    if en == errno.ENAMETOOLONG:
        return _Line(rcode if reading else 2, f"the file name is too long ({why})", file=f,
                     fix="give a shorter path (at most 255 bytes a name)")
    if en == errno.EISDIR:
        return _Line(rcode if reading else 2, "this is a folder, where a file is expected",
                     file=f, fix="give the path of a file, or remove the folder in the way")
    if en == errno.ENOTDIR:
        return _Line(rcode if reading else 2, "a part of this path is a file, not a folder",
                     file=f, fix="check the path; a file stands where a folder should be")
    if en == errno.ELOOP:
        return _Line(rcode if reading else 2, "too many symbolic links (a loop?)", file=f,
                     fix="check the links along the path")
    if en in (errno.EMFILE, errno.ENFILE):
        return _Line(4, f"too many open files ({why})", file=f,
                     fix="raise the limit (ulimit -n 4096) or close other programs")
    if en == errno.ENOMEM:
        return _Line(4, f"out of memory ({why})", file=f,
                     fix="free memory or ask for less (smaller --size, fewer --frames)")
    if en == errno.EPIPE:
        return _Line(4, "cannot write: the reading end closed (broken pipe)", file=f,
                     fix="check the program the output goes to (ffmpeg for an MP4)")
    return _Line(rcode if reading else 4, f"cannot {verb} ({why})", file=f,
                 fix="check the file and the disk" if reading else
                     "check the disk, or give --out another folder")


def _final_name(f: str, out: str) -> str:
    """A file in the output folder's staging folder, by the name it was to have in ``out``."""
    from pathlib import Path
    parts = Path(f).parts
    for i, part in enumerate(parts):
        if "staging" in part and i + 1 < len(parts):
            return str(Path(out, *parts[i + 1:]))
    return f


def _in_output(f: str, out: str) -> bool:
    """``f`` is the output folder, inside it, or a staging sibling (``out.*``) of it."""
    import os
    f, out = os.path.abspath(f), os.path.abspath(out)
    return (f == out or f.startswith(out + os.sep)
            or (os.path.dirname(f) == os.path.dirname(out)
                and os.path.basename(f).startswith(os.path.basename(out))))


_WRITE_ONLY = {28, 122, 27, 30}   # ENOSPC, EDQUOT, EFBIG, EROFS (Linux numbers)


def _toml_line(tb) -> str | None:
    """'line N' of the TOML document being parsed where a traceback stopped."""
    while tb is not None:
        loc = tb.tb_frame.f_locals
        if "tomllib" in tb.tb_frame.f_code.co_filename and isinstance(loc.get("src"), str) \
                and isinstance(loc.get("pos"), int):
            return f"line {loc['src'].count(chr(10), 0, loc['pos']) + 1}"
        tb = tb.tb_next
    return None


def _gl_error(e: BaseException) -> bool:
    mod = type(e).__module__ or ""
    if mod.split(".")[0] in ("moderngl", "_moderngl", "glcontext", "moderngl_window"):
        return True
    import traceback
    names = [fs.filename.replace("\\", "/") for fs in traceback.extract_tb(e.__traceback__)]
    return bool(names) and any(p in names[-1] for p in ("/glcontext/", "/moderngl/",
                                                         "/moderngl_window/"))


def user_error(e: BaseException, *, scene: str | None = None, inputs: tuple = (),
               out: str | None = None) -> SkinwrinklesError | None:
    """The one-line user error an exception stands for, or None for a bug.

    The top-level handler of the command line calls it for every exception
    that is not already a :class:`SkinwrinklesError`: ``RecursionError``
    (input nested deeper than Python can parse), ``MemoryError`` (including
    an address-space limit, ``ulimit -v``), :class:`OSError` (by errno, see
    :func:`from_os_error`), OpenGL errors and a missing driver, and numba's
    "cannot cache" when no cache folder is writable.

    Parameters
    ----------
    e : BaseException
        The exception, with its traceback.
    scene : str, optional
        The command's scene file (named by errors in it).
    inputs : tuple of str
        The command's other input files.
    out : str, optional
        The command's output folder.

    Returns
    -------
    SkinwrinklesError or None
        None when ``e`` is a bug (exit 1, with its traceback).
    """
    import traceback
    if isinstance(e, SkinwrinklesError):
        return e
    frames = [fs.filename.replace("\\", "/") for fs in traceback.extract_tb(e.__traceback__)]
    if isinstance(e, RecursionError):
        names = {fs.name for fs in traceback.extract_tb(e.__traceback__)}
        if names & {"parse_setting", "apply_settings", "set_value"}:
            return _Line(2, "the value is nested too deeply to read", place="--set",
                         fix="give a plain value, e.g. --set render.background=[0.1, 0.1, 0.1]")
        if any("/tomllib/" in f for f in frames) or any(f.endswith("/scene.py") for f in frames):
            return _Line(2, "nested too deeply to read (arrays or tables inside one another "
                         "thousands deep)", file=scene, place=_toml_line(e.__traceback__),
                         fix="flatten the nesting; a scene needs at most a few levels")
        src = next((i for i in inputs if i), scene)
        return _Line(3, "nested too deeply to read (a structure inside itself thousands "
                     "of times, e.g. a glTF node chain)", file=src,
                     fix="flatten the file's hierarchy in the modelling tool")
    if isinstance(e, MemoryError):
        lim = _limit("RLIMIT_AS")
        msg = str(e).strip().rstrip(".")
        what = f"out of memory ({msg})" if msg else "out of memory"
        if lim:
            what += f" under the address-space limit of {lim} (ulimit -v)"
        return _Line(4, what, file=scene or out,
                     fix="ask for less (smaller --size, fewer --frames)"
                         + (" or raise the limit" if lim else " or free memory"))
    if isinstance(e, OSError) and not _gl_error(e):
        rcode = 3
        f = _file_of(e)
        if f is not None and scene is not None and str(f) == str(scene):
            rcode = 2
        return from_os_error(e, code=rcode, out=out)
    if _gl_error(e) or "EGL" in str(e):
        text = str(e).strip() or type(e).__name__
        if any(w in text.lower() for w in ("egl", "device", "display", "context", "glx")):
            return _Line(4, f"no usable OpenGL driver ({text})", file=scene,
                         fix="install Mesa's EGL (libegl1, libgl1-mesa-dri), check "
                             "__EGL_VENDOR_LIBRARY_FILENAMES, or run on a machine with a GPU")
        return _Line(4, f"the OpenGL driver refused ({text})", file=scene, place="[render]",
                     fix="lower render.size, render.samples or render.shadow_size, "
                         "or use another GL driver")
    if isinstance(e, RuntimeError) and "cannot cache function" in str(e):
        return _Line(4, f"numba cannot write its cache ({e})", file=None,
                     fix="set NUMBA_CACHE_DIR to a folder you can write to")
    return None
