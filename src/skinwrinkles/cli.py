"""The ``skinwrinkles`` command line.

Each subcommand lives in ``skinwrinkles.commands.<name>`` and defines
``add_arguments(parser)`` and ``run(args) -> int``; modules are imported only
when their command runs, so ``skinwrinkles --help`` is instant. User errors
(:class:`~skinwrinkles.core.errors.SkinwrinklesError`) print one line and exit with
their code; Ctrl-C and SIGTERM exit with 130 and leave output folders as they
were (see :mod:`skinwrinkles.io.output`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import logging
import os
import signal
import sys
import tempfile
import warnings

from skinwrinkles.core.errors import (EXIT_INTERRUPTED, SkinwrinklesError, escape_controls,
                                      user_error)

__all__ = ["main", "COMMANDS", "report", "numba_cache_fallback"]

COMMANDS = {
    "demo": "make every figure of the paper from the bundled body parts, with an index.html",
    "parts": "list the bundled body parts and scenes",
    "inspect": "list what a mesh file holds (materials, nodes, UV islands and tiles) for part.select",
    "map": "map a body part into texture space and write the Figure 3/4 pictures",
    "fine": "carve fine-scale wrinkles: two height fields, their sum and a normal map",
    "large": "generate large-scale wrinkles: refined and wrinkled meshes",
    "animate": "animate a scene and modulate its wrinkles by skin shrinkage",
    "render": "render a scene offscreen to PNG frames and an MP4",
    "view": "open the interactive viewer (or run it headless with --headless)",
    "compare": "distance between two meshes, both ways, with a heat map",
    "forehead": "the paper's forehead experiment on the ICT-FaceKit scans",
    "export": "export the wrinkled mesh and its maps for Blender, Unreal or Unity",
    "blender-addon": "write the Blender add-on that imports an export and plays its wrinkles",
    "infer": "infer direction fields and large wrinkles from how the animation compresses the skin",
    "batch": "run a jobs file of scenes, shots and outputs as Dask tasks (reruns skip what is done)",
}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="skinwrinkles",
        description="Model, animate and render wrinkles on human skin "
                    "(after Bando, Kuratate and Nishita, Pacific Graphics 2002).",
        epilog="Exit codes: 0 ok, 1 internal error, 2 bad command line or scene, "
               "3 bad input data, 4 refused (too much memory), 130 interrupted.")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_ in COMMANDS.items():
        sub.add_parser(name, help=help_, description=help_, add_help=False)
    return p


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return f"skinwrinkles {version('skinwrinkles')}"
    except PackageNotFoundError:
        return "skinwrinkles (not installed)"


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, like the rest
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


_COMPILER_DIRS = ("/numba/", "/llvmlite/")


def _in_compiler(frame) -> bool:
    """True while numba compiles or loads a kernel from its cache (Python frames of it)."""
    while frame is not None:
        if any(d in frame.f_code.co_filename.replace("\\", "/") for d in _COMPILER_DIRS):
            return True
        frame = frame.f_back
    return False


def _on_signal(signum, frame):
    """SIGINT or SIGTERM: raise KeyboardInterrupt, but not inside numba's compiler.

    A KeyboardInterrupt raised while numba compiles or loads a cached kernel can
    be swallowed (the run goes on) or crash the interpreter (SIGSEGV, seen with
    Ctrl-C during the first raster kernel); so there it waits, re-checked every
    50 ms by SIGALRM, until the compiler returns. A second signal meanwhile is
    not held.
    """
    again = signum != signal.SIGALRM and _pending
    if _in_compiler(frame) and not again:   # a second Ctrl-C does not wait
        _pending.append(signum)
        signal.signal(signal.SIGALRM, _on_signal)
        signal.setitimer(signal.ITIMER_REAL, 0.05)
        return
    signal.setitimer(signal.ITIMER_REAL, 0)
    _pending.clear()
    raise KeyboardInterrupt


_pending: list[int] = []


class _WarningsToStderr(logging.Handler):
    """The library's log records of WARNING and above as ``skinwrinkles: warning: ...`` lines.

    Library code logs through :mod:`logging` (``logging.getLogger(__name__)``);
    the command line shows what a user must see. The stream is looked up at
    each record, so a redirected ``sys.stderr`` gets it.
    """

    def __init__(self) -> None:
        super().__init__(logging.WARNING)

    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(f"skinwrinkles: {record.levelname.lower()}: "
                  f"{escape_controls(record.getMessage())}", file=sys.stderr)
        except Exception:  # (a logging handler must never raise)
            self.handleError(record)


def _name_scene_file(e: SkinwrinklesError, args: argparse.Namespace) -> None:
    """An error at a scene key that names no file is about the command's scene file."""
    scene = getattr(args, "scene", None)
    if e.file is not None or not e.place or not isinstance(scene, str):
        return
    from skinwrinkles.scene import SECTIONS, resolve_scene_path
    if e.place.strip("[]").split(".")[0].split("[")[0] not in SECTIONS:  # "[mapping]" too
        return
    try:
        e.file = str(resolve_scene_path(scene))
    except SkinwrinklesError:
        pass


class _StreamWrapper(io.TextIOBase):
    """A text stream that passes everything but ``write`` to the stream it wraps."""

    def __init__(self, stream) -> None:
        self._s = stream

    def flush(self) -> None:
        self._s.flush()

    def isatty(self) -> bool:
        return bool(getattr(self._s, "isatty", lambda: False)())

    def fileno(self) -> int:
        return self._s.fileno()

    @property
    def encoding(self):
        return getattr(self._s, "encoding", "utf-8")


class _EscapingStdout(_StreamWrapper):
    """sys.stdout with control characters escaped (a scene name's escape sequences)."""

    def write(self, text: str) -> int:
        self._s.write(escape_controls(text, keep="\n\t"))
        return len(text)


class _TrackedStderr(_StreamWrapper):
    """sys.stderr that remembers whether its last line was finished.

    A progress bar (tqdm) leaves its line open; the error line then starts on
    a line of its own.
    """

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self.open_line = False

    def write(self, text: str) -> int:
        self._s.write(text)
        if text:
            self.open_line = not text.endswith("\n")
        return len(text)

    def end_line(self) -> None:
        """Close a line a progress bar left open (cleared on a terminal)."""
        if self.open_line:
            self._s.write("\r\x1b[K" if self.isatty() else "\n")
            self.open_line = False


@contextlib.contextmanager
def _native_stderr_captured(enabled: bool):
    """Point file descriptor 2 at a temporary file while the command runs.

    C libraries (Mesa's EGL, OpenBLAS) and child programs (ffmpeg) write
    their warnings straight to descriptor 2, past Python; without
    ``--verbose`` they are kept aside, so the command's own lines (progress,
    ``skinwrinkles: warning:``, the one error line) stay the only ones. Python's
    ``sys.stderr``, when it is descriptor 2, keeps writing to the real one.
    Yields a function that returns what was captured.
    """
    if not enabled:
        yield lambda: ""
        return
    try:
        saved = os.dup(2)
    except OSError:
        yield lambda: ""
        return
    tmp = tempfile.TemporaryFile()
    old_stderr = sys.stderr
    real = None
    try:
        try:
            sys.stderr.flush()
        except (OSError, ValueError, AttributeError):
            pass
        if getattr(sys.stderr, "fileno", None) is not None:
            try:
                if sys.stderr.fileno() == 2:
                    real = open(saved, "w", buffering=1, closefd=False,
                                encoding=getattr(sys.stderr, "encoding", None) or "utf-8",
                                errors="backslashreplace")
            except (OSError, ValueError, io.UnsupportedOperation):
                real = None
        os.dup2(tmp.fileno(), 2)
        if real is not None:
            sys.stderr = real

        def captured() -> str:
            tmp.flush()
            tmp.seek(0)
            return tmp.read().decode("utf-8", "replace")
        yield captured
    finally:
        if real is not None:
            real.flush()
            sys.stderr = old_stderr
            real.close()
        os.dup2(saved, 2)
        os.close(saved)
        tmp.close()


def _quiet_unraisable(unraisable) -> None:  # "Exception ignored in ..." noise
    pass


def _writable(folder: str) -> bool:
    """A file can be created in ``folder`` (made if missing), as numba's cache will."""
    try:
        os.makedirs(folder, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
        return True
    except OSError:
        return False


def numba_cache_fallback() -> str | None:
    """Give numba a writable cache folder when neither of its own is writable.

    numba caches compiled kernels beside the package's sources
    (``__pycache__``) or under the user's cache folder (``~/.cache``); when the
    package folder is read-only and the home directory unwritable it would
    refuse to import the kernels ("cannot cache function"). Then, and when
    ``NUMBA_CACHE_DIR`` names a folder that cannot be written,
    ``NUMBA_CACHE_DIR`` is set to a folder in the system's temporary folder.

    Returns
    -------
    str or None
        The folder it set, or None when numba's own choice is writable.
    """
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        if _writable(given):
            return None
    else:
        pkg = os.path.dirname(os.path.abspath(__file__))
        sources = [os.path.join(pkg, d, "__pycache__") for d in ("wrinkles", "texture",
                                                                  "dynamics", "motion")]
        if all(_writable(d) for d in sources):
            return None
        home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                 ".cache")
        if _writable(os.path.join(home, "numba")):
            return None
    folder = os.path.join(tempfile.gettempdir(), f"skinwrinkles-numba-{os.getuid()}"
                          if hasattr(os, "getuid") else "skinwrinkles-numba")
    os.environ["NUMBA_CACHE_DIR"] = folder
    if "numba" in sys.modules:   # imported already (a caller of main()): tell its config
        try:
            sys.modules["numba"].config.CACHE_DIR = folder
        except AttributeError:
            pass
    return folder


def _inputs(args: argparse.Namespace) -> tuple[str | None, tuple, str | None]:
    """(scene file, other input files, output folder) of a command's arguments."""
    scene = getattr(args, "scene", None)
    if isinstance(scene, str):
        try:
            from skinwrinkles.scene import resolve_scene_path
            scene = str(resolve_scene_path(scene))
        except Exception:
            pass
    else:
        scene = None
    inputs = tuple(str(getattr(args, k)) for k in ("a", "b") if getattr(args, k, None))
    out = getattr(args, "out", None)
    return scene, inputs, (str(out) if out else None)


def report(e: BaseException, command: str, args: argparse.Namespace | None = None
           ) -> tuple[int, str] | None:
    """The exit code and the one error line for an exception, or None for a bug.

    Parameters
    ----------
    e : BaseException
        What the command raised.
    command : str
        The subcommand's name (``fine``, ``render``...), the line's prefix.
    args : argparse.Namespace, optional
        The command's arguments: its scene, inputs and ``--out`` are named when
        the error itself names no file.

    Returns
    -------
    (int, str) or None
        The exit code of :mod:`skinwrinkles.core.errors` and the line
        ``skinwrinkles CMD: error: FILE: PLACE: PROBLEM (fix: FIX)``, control
        characters escaped; None when ``e`` is a bug (exit 1, traceback).
    """
    scene, inputs, out = _inputs(args) if args is not None else (None, (), None)
    err = user_error(e, scene=scene, inputs=inputs, out=out)
    if err is None:
        return None
    if args is not None:
        _name_scene_file(err, args)
    return err.exit_code, f"skinwrinkles {command}: error: {escape_controls(err.line())}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program's name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (also the script's): 0 success, 1 a bug (with its
        traceback), 2 a bad command line or scene, 3 bad input data, 4
        refused (memory, disk, limits, no GL driver), 130 interrupted. Every
        other outcome is one ``skinwrinkles CMD: error: ...`` line, last.
    """
    as_script = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    top = _parser()
    if not argv or argv[0] not in COMMANDS:
        top.parse_args(argv)  # --help, --version, or an error for an unknown command
        top.print_help()
        return 2
    name = argv[0]
    numba_cache_fallback()
    try:
        module = importlib.import_module(f"skinwrinkles.commands.{name.replace('-', '_')}")
    except ModuleNotFoundError as e:
        if e.name == f"skinwrinkles.commands.{name.replace('-', '_')}":
            print(f"skinwrinkles: error: the '{name}' command is not available in this build",
                  file=sys.stderr)
            return 2
        raise
    parser = _ArgumentParser(prog=f"skinwrinkles {name}", description=COMMANDS[name])
    module.add_arguments(parser)
    parser.add_argument("--verbose", action="store_true",
                        help="also show third-party warnings (numpy, PIL, ffmpeg, the GL "
                             "driver) on stderr")
    args = parser.parse_args(argv[1:])
    verbose = bool(getattr(args, "verbose", False))
    log = logging.getLogger("skinwrinkles")
    handler = _WarningsToStderr()
    log.addHandler(handler)
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    old[signal.SIGALRM] = signal.getsignal(signal.SIGALRM)   # _on_signal may borrow it
    old_hook, old_stdout = sys.unraisablehook, sys.stdout
    line: str | None = None
    code = 0
    try:
        with warnings.catch_warnings(), _native_stderr_captured(not verbose) as captured:
            if not verbose:
                warnings.simplefilter("ignore")
                sys.unraisablehook = _quiet_unraisable
            sys.stdout = _EscapingStdout(old_stdout)
            plain_stderr = sys.stderr
            tracked = sys.stderr = _TrackedStderr(plain_stderr)
            try:
                code = int(module.run(args) or 0)
            except KeyboardInterrupt:
                line = (f"skinwrinkles {name}: interrupted; the output folder was left as "
                        "it was")
                code = EXIT_INTERRUPTED
            except BaseException as e:
                if isinstance(e, SystemExit):
                    raise
                got = report(e, name, args)
                if got is None:            # a bug: what the libraries said, then the traceback
                    noise = captured()
                    if noise:
                        sys.stderr.write(noise)
                    raise
                code, line = got
            finally:
                sys.stdout = old_stdout
                sys.stderr = plain_stderr
                if line is not None:
                    tracked.end_line()
        if line is not None:
            print(line, file=sys.stderr)
        return code
    finally:
        sys.stdout = old_stdout
        if not as_script:     # a script keeps it: interpreter shutdown noise too
            sys.unraisablehook = old_hook
        log.removeHandler(handler)
        if signal.getsignal(signal.SIGALRM) is _on_signal:
            signal.setitimer(signal.ITIMER_REAL, 0)
        _pending.clear()
        for s, h in old.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
