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
import errno
import importlib
import logging
import signal
import sys

from skinwrinkles.core.errors import EXIT_INTERRUPTED, SkinwrinklesError

__all__ = ["main", "COMMANDS"]

COMMANDS = {
    "demo": "make every figure of the paper from the bundled body parts, with an index.html",
    "parts": "list the bundled body parts and scenes",
    "map": "map a body part into texture space and write the Figure 3/4 pictures",
    "fine": "carve fine-scale wrinkles: two height fields, their sum and a normal map",
    "large": "generate large-scale wrinkles: refined and wrinkled meshes",
    "animate": "animate a scene and modulate its wrinkles by skin shrinkage",
    "render": "render a scene offscreen to PNG frames and an MP4",
    "view": "open the interactive viewer (or run it headless with --headless)",
    "compare": "distance between two meshes, both ways, with a heat map",
    "forehead": "the paper's forehead experiment on the ICT-FaceKit scans",
    "export": "export the wrinkled mesh and its maps for Blender, Unreal or Unity",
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
_DISK_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM}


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
            print(f"skinwrinkles: {record.levelname.lower()}: {record.getMessage()}",
                  file=sys.stderr)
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


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (also used as the script's)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    top = _parser()
    if not argv or argv[0] not in COMMANDS:
        top.parse_args(argv)  # --help, --version, or an error for an unknown command
        top.print_help()
        return 2
    name = argv[0]
    try:
        module = importlib.import_module(f"skinwrinkles.commands.{name}")
    except ModuleNotFoundError as e:
        if e.name == f"skinwrinkles.commands.{name}":
            print(f"skinwrinkles: error: the '{name}' command is not available in this build",
                  file=sys.stderr)
            return 2
        raise
    parser = _ArgumentParser(prog=f"skinwrinkles {name}", description=COMMANDS[name])
    module.add_arguments(parser)
    args = parser.parse_args(argv[1:])
    log = logging.getLogger("skinwrinkles")
    handler = _WarningsToStderr()
    log.addHandler(handler)
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    old[signal.SIGALRM] = signal.getsignal(signal.SIGALRM)   # _on_signal may borrow it
    try:
        return int(module.run(args) or 0)
    except SkinwrinklesError as e:
        _name_scene_file(e, args)
        print(f"skinwrinkles {name}: error: {e.line()}", file=sys.stderr)
        return e.exit_code
    except OSError as e:
        if e.errno not in _DISK_ERRORS:
            raise
        # the disk is full or read-only: nothing was moved into the output folder
        code = 4 if e.errno in (errno.ENOSPC, errno.EDQUOT) else 2
        print(f"skinwrinkles {name}: error: {e.filename or '?'}: cannot write "
              f"({e.strerror}) (fix: free some space or give --out another folder)",
              file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print(f"skinwrinkles {name}: interrupted; the output folder was left as it was",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        log.removeHandler(handler)
        if signal.getsignal(signal.SIGALRM) is _on_signal:
            signal.setitimer(signal.ITIMER_REAL, 0)
        _pending.clear()
        for s, h in old.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
