"""Reading ``.spd`` sources without trusting the file system.

Every source the front end reads (the file given on the command line, an
``include``d file) goes through :func:`read_source_file`: only a regular file is
read (``/dev/zero``, ``/dev/urandom``, a FIFO or a directory would hang, eat the
memory or fail obscurely), at most a size limit is read, and the text must be
UTF-8. A failure raises :class:`SourceError`, an :class:`~spdl.diagnostics.SpdlError`
with one coded diagnostic, so no caller sees an ``OSError``.

The size limit is :data:`DEFAULT_MAX_SOURCE_BYTES` (16 MiB, about 60,000 jobs
written out), overridden by the environment variable ``SPDL_MAX_SOURCE_BYTES``
or by the ``limit`` argument. It bounds a whole model: the includes share it.
"""

from __future__ import annotations

import difflib
import os
import stat
from pathlib import Path
from typing import BinaryIO

from spdl.diagnostics import Diagnostic, Span, SpdlError

#: bytes one model may read (the top file and its includes together)
DEFAULT_MAX_SOURCE_BYTES = 16 * 2**20
#: the environment variable that overrides :data:`DEFAULT_MAX_SOURCE_BYTES`
LIMIT_VARIABLE = "SPDL_MAX_SOURCE_BYTES"


#: a file the user named that cannot be read (E501 is an ``include``'s)
INPUT_CODE = "E505"


class SourceError(SpdlError):
    """A source could not be read: ``code`` (E501 not found or unreadable, E504 not a
    regular file, E005 too large) and ``reason`` (worded for "cannot read X: <reason>")."""

    def __init__(self, code: str, name: str, reason: str, help: str | None = None, span: Span | None = None):
        self.code, self.name, self.reason, self.help = code, name, reason, help
        message = f"file not found: {name}" if reason == "not found" else f"cannot read {name}: {reason}"
        super().__init__([Diagnostic(code, message, span, help=help)])


def env_limit(variable: str, default: int) -> int:
    """A limit overridden by the environment variable ``variable`` (a number), else ``default``."""
    raw = os.environ.get(variable, "").strip()
    if raw:
        try:
            return max(0, int(float(raw)))
        except (ValueError, OverflowError):
            pass  # a malformed override does not lift the limit
    return default


def max_source_bytes(limit: int | None = None) -> int:
    """The size limit in force: ``limit`` if given, else ``$SPDL_MAX_SOURCE_BYTES``, else 16 MiB."""
    if limit is not None:
        return max(0, int(limit))
    return env_limit(LIMIT_VARIABLE, DEFAULT_MAX_SOURCE_BYTES)


#: how to include a hard-linked file
HARD_LINKS_HELP = "replace the link with a copy of the file (e.g. `cp --remove-destination ORIGINAL FILE`)"


def hard_links_reason(links: int) -> str:
    return f"it has {links} hard links, and its other names may be outside the project (no path check can see them)"


def link_count(path: str) -> int | None:
    """How many hard links the file at ``path`` has (None when nothing is there)."""
    try:
        return os.stat(path).st_nlink
    except (OSError, ValueError):
        return None


def too_large_help() -> str:
    return f"split the model into smaller files, or raise the limit with the environment variable {LIMIT_VARIABLE}"


def read_source_file(path: str | os.PathLike[str], limit: int | None = None, name: str | None = None,
                     single_link: bool = False) -> str:
    """The text of the regular file ``path`` (a BOM dropped), at most ``limit`` bytes.

    The file is opened without blocking (a FIFO does not wait for a writer) and
    checked with ``fstat`` on the open descriptor, so a file swapped for a device
    between a check and the read is still refused. With ``single_link`` (an include)
    a file with more than one hard link is refused as E503: its other names may lie
    outside the project, where no path check can see them. Raises :class:`SourceError`.
    """
    shown = name if name is not None else str(path)
    cap = max_source_bytes(limit)
    if "\0" in os.fspath(path):
        raise SourceError("E504", shown, "the path contains a NUL character")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise SourceError("E501", shown, "not found") from None
    except OSError as error:
        raise SourceError("E501", shown, _reason(error)) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise SourceError("E504", shown, f"it is {_kind(info.st_mode)}, not a regular file",
                              help="give the path of a `.spd` file")
        if single_link and info.st_nlink > 1:
            raise SourceError("E503", shown, hard_links_reason(info.st_nlink), help=HARD_LINKS_HELP)
        if info.st_size > cap:
            raise SourceError("E005", shown, f"it has {info.st_size:,} bytes; the limit is {cap:,}", help=too_large_help())
        with os.fdopen(fd, "rb", closefd=True) as handle:
            fd = -1
            data = handle.read(cap + 1)
    except OSError as error:
        raise SourceError("E501", shown, _reason(error)) from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > cap:  # it grew while being read
        raise SourceError("E005", shown, f"it has more than {cap:,} bytes", help=too_large_help())
    return decode_source(data, shown)


def read_source_stream(stream: BinaryIO, name: str = "<stdin>", limit: int | None = None) -> str:
    """Standard input (or any binary stream) read up to the size limit; raises :class:`SourceError`."""
    cap = max_source_bytes(limit)
    try:
        data = stream.read(cap + 1)
    except OSError as error:
        raise SourceError("E501", name, _reason(error)) from None
    if len(data) > cap:
        raise SourceError("E005", name, f"it has more than {cap:,} bytes", help=too_large_help())
    return decode_source(data, name)


def decode_source(data: bytes, name: str) -> str:
    """UTF-8 (a BOM allowed); anything else is E501 with the line of the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line, column = _byte_position(data, error.start)
        raise SourceError("E501", name, f"it is not UTF-8 text (invalid byte on line {line})",
                          span=Span(name, line, column, line, column + 1)) from None


def _byte_position(data: bytes, offset: int) -> tuple[int, int]:
    """Line and column (1-based, in characters) of byte ``offset``, lines ended as the lexer ends them
    (LF, CR LF or a bare CR)."""
    before = data[:offset]
    line = before.count(b"\n") + before.count(b"\r") - before.count(b"\r\n") + 1
    start = max(before.rfind(b"\n"), before.rfind(b"\r")) + 1
    return line, len(before[start:].decode("utf-8", "replace").removeprefix("\ufeff")) + 1


def is_regular_file(path: str) -> bool | None:
    """True for a regular file, False for anything else that exists, None when nothing is there."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return None


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def _reason(error: OSError) -> str:
    if isinstance(error, IsADirectoryError):
        return "it is a directory, not a regular file"
    if isinstance(error, PermissionError):
        return "permission denied"
    return error.strerror or error.__class__.__name__


__all__ = [
    "DEFAULT_MAX_SOURCE_BYTES",
    "LIMIT_VARIABLE",
    "SourceError",
    "decode_source",
    "hard_links_reason",
    "link_count",
    "is_regular_file",
    "max_source_bytes",
    "read_source_file",
    "read_source_stream",
]


def input_problem(refused: SourceError, name: str) -> Diagnostic:
    """The reader's E501 (worded for an include) as E505 for a file the user named (on the command line, or to
    :func:`spdl.load`/:func:`spdl.check`), with what to check."""
    if refused.code != "E501":
        return refused.diagnostics[0]
    if refused.reason == "not found":
        return Diagnostic(INPUT_CODE, f"input file not found: {name}", help=missing_help(name))
    if refused.reason == "permission denied":
        return Diagnostic(INPUT_CODE, f"cannot read {name}: permission denied",
                          help="check the file's permissions (ls -l), or run as a user who may read it")
    return Diagnostic(INPUT_CODE, f"cannot read {name}: {refused.reason}",
                      help=refused.help or ("save the file as UTF-8" if "UTF-8" in refused.reason else None))


def missing_help(name: str) -> str:
    """Where a missing path was looked for, and a file of a close name in that folder if there is one."""
    folder = Path(name).parent
    try:
        if not folder.is_dir():
            return f"the folder {folder} does not exist either (paths are relative to {Path.cwd()})"
        names = [p.name for p, _ in zip(folder.iterdir(), range(10_000), strict=False) if p.suffix == ".spd"]
    except OSError:
        return f"paths are relative to the current folder, {Path.cwd()}"
    close = difflib.get_close_matches(Path(name).name, names, n=1)
    if close:
        return f"did you mean {folder / close[0] if str(folder) != '.' else close[0]}?"
    return f"paths are relative to the current folder, {Path.cwd()}"
