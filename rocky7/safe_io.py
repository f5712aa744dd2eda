"""Reading a file the user named, safely: the one place every input path goes through.

A path given on the command line or in a mission (a mission, a ``use`` library, a terrain file, a
results table) may be anything: a device that never ends (``/dev/zero``), a FIFO nobody writes, a
socket, a folder, a symlink loop, a file of gigabytes.  :func:`read_bytes_capped` opens it without
blocking (``O_NONBLOCK``: a FIFO opens at once), checks on the open descriptor that it is a regular
file (no race between a check and the read), and reads at most ``cap`` bytes — the cap is enforced
while reading, never trusted from ``st_size`` (0 for a device).  Every failure is a
:class:`UnsafeFile` with a message and a hint for people; nothing else escapes.

Pure standard library, so ``rocky7 check`` stays fast.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from rocky7.errors import UserError

CHUNK = 1 << 20
MAX_TERRAIN_FILE_BYTES = 1 << 20  # [bytes] a terrain file (TOML) larger than 1 MiB is refused (project choice)


class UnsafeFile(UserError):
    """A path that is not a readable regular file within the size cap: ``message`` says why, ``hint`` what to do."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message + (f"\n  hint: {hint}" if hint else ""))
        self.message, self.hint = message, hint


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    return "not a regular file"


def _open_error(err: OSError, what: str) -> UnsafeFile:
    if err.errno == errno.ENOENT:
        return UnsafeFile("no such file", f"check the path of the {what}")
    if err.errno == errno.ELOOP:
        return UnsafeFile("a loop of symbolic links", "point the link at a real file")
    if err.errno == errno.EACCES:
        return UnsafeFile("permission denied", "check the file's permissions")
    if err.errno == errno.ENOTDIR:
        return UnsafeFile("a part of the path is not a folder", "check the path")
    if err.errno == errno.ENAMETOOLONG:
        return UnsafeFile("the path is too long", "check the path")
    if err.errno == errno.ENXIO:  # a socket opened as a file
        return UnsafeFile(f"is a socket, not a {what} file", f"name a regular {what} file")
    return UnsafeFile(f"cannot read the file: {err.strerror or err}")


def _size_text(n: int) -> str:
    return f"{n / 2**20:g} MiB" if n >= 2**20 else f"{n / 2**10:g} KiB"


def check_regular(path: str | os.PathLike, what: str = "file") -> Path:
    """``path`` if it names an existing regular file (symlinks followed); :class:`UnsafeFile` otherwise.
    Does not open it (a FIFO is not opened at all)."""
    p = Path(path)
    if "\x00" in os.fspath(p):
        raise UnsafeFile("the path contains a NUL character", "check the path")
    try:
        st = os.stat(p)
    except OSError as err:
        raise _open_error(err, what) from None
    kind = _kind(st.st_mode)
    if kind is not None:
        raise UnsafeFile(f"is {kind}, not a {what} file", f"name a regular {what} file")
    return p


def read_bytes_capped(path: str | os.PathLike, cap: int, what: str = "file") -> bytes:
    """The bytes of ``path``, a regular file of at most ``cap`` bytes; :class:`UnsafeFile` otherwise."""
    p = os.fspath(path)
    if "\x00" in p:
        raise UnsafeFile("the path contains a NUL character", "check the path")
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise _open_error(err, what) from None
    try:
        st = os.fstat(fd)
        kind = _kind(st.st_mode)
        if kind is not None:
            raise UnsafeFile(f"is {kind}, not a {what} file", f"name a regular {what} file")
        os.set_blocking(fd, True)
        chunks: list[bytes] = []
        total = 0
        while True:
            block = os.read(fd, min(CHUNK, cap + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
            if total > cap:
                raise UnsafeFile(f"the file is larger than {_size_text(cap)}, the most a {what} may be",
                                 f"is this really a {what}?")
        return b"".join(chunks)
    except OSError as err:
        if err.errno == errno.EISDIR:
            raise UnsafeFile(f"is a folder, not a {what} file", f"name a regular {what} file") from None
        raise UnsafeFile(f"cannot read the file: {err.strerror or err}") from None
    finally:
        os.close(fd)


def read_text_capped(path: str | os.PathLike, cap: int, what: str = "file") -> str:
    """:func:`read_bytes_capped` decoded as UTF-8 (a leading BOM dropped); :class:`UnsafeFile` when the
    bytes are not UTF-8, naming the line."""
    data = read_bytes_capped(path, cap, what)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise UnsafeFile(f"line {line}: the file is not UTF-8 text (byte 0x{data[err.start]:02x})",
                         f"save the {what} as UTF-8") from None
    return text[1:] if text.startswith("\ufeff") else text


def resolve_inside(path: str | os.PathLike, bases: list[Path]) -> Path | None:
    """``path`` resolved (symlinks followed) if it lies inside one of ``bases`` (also resolved), else None.
    A symlink loop resolves to None too (``resolve`` raises on it)."""
    try:
        target = Path(path).resolve()
    except (OSError, RuntimeError):
        return None
    for b in bases:
        try:
            if target.is_relative_to(b.resolve()):
                return target
        except (OSError, RuntimeError):
            continue
    return None


def read_input(path: str | os.PathLike, cap: int, what: str = "file") -> bytes:
    """:func:`read_bytes_capped` for a path named on the command line: the error names the path
    (``rocky7: error: PATH: is a named pipe (FIFO), not a terrain file``)."""
    try:
        return read_bytes_capped(path, cap, what)
    except UnsafeFile as err:
        raise UnsafeFile(f"{os.fspath(path)}: {err.message}", err.hint) from None
