"""The autopilot's file system as MAVLink FTP sees it: in memory, or a real directory.

Paths are ``/``-separated and relative to the file system's root whatever their leading
``/`` (ArduPilot serves SITL's working directory and a board's SD card the same way); ``.``
parts are dropped and ``..`` is refused, so nothing outside the root is reachable. Failures
raise :class:`FtpFsError` with the POSIX errno the FTP server reports.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import NamedTuple, Protocol

from simulator.base.errors import SimulatorError

__all__ = [
    "DirectoryFileSystem",
    "Entry",
    "FileSystem",
    "FtpFsError",
    "MemoryFileSystem",
    "normalise_path",
]

_MAX_TOTAL_BYTES = 16 * 1024 * 1024  # a test tool's file system: enough for scripts and logs


class FtpFsError(SimulatorError, OSError):
    """A file-system operation failed; ``errno`` says why."""

    def __init__(self, code: int, path: str) -> None:
        super().__init__(code, f"{os.strerror(code)}: {path!r}")
        self.errno = code
        self.path = path


class Entry(NamedTuple):
    """One directory entry."""

    name: str
    is_dir: bool
    size: int


def normalise_path(path: str) -> str:
    """``path`` relative to the root ("" is the root); ``..`` raises EACCES."""
    parts = [p for p in path.strip().split("/") if p not in ("", ".")]
    if ".." in parts:
        raise FtpFsError(errno.EACCES, path)
    return "/".join(parts)


def _parent(path: str) -> str:
    return path.rpartition("/")[0]


class FileSystem(Protocol):
    """What the FTP server needs of a file system (paths as the client sent them)."""

    def stat(self, path: str) -> Entry | None:
        """The entry at ``path``, None if nothing is there."""

    def read(self, path: str, offset: int, size: int) -> bytes:
        """At most ``size`` bytes of a file from ``offset`` (b"" at or past the end)."""

    def create(self, path: str, *, truncate: bool) -> None:
        """Create a file (its directory must exist), or open an existing one for writing."""

    def write(self, path: str, offset: int, data: bytes) -> None:
        """Write ``data`` at ``offset`` of an existing file (a gap reads as zeros)."""

    def mkdir(self, path: str) -> None:
        """Create a directory (its parent must exist)."""

    def remove(self, path: str) -> None:
        """Remove a file, or an empty directory."""

    def rename(self, old: str, new: str) -> None:
        """Rename a file or directory."""

    def listdir(self, path: str) -> list[Entry]:
        """The entries of a directory, sorted by name."""


class MemoryFileSystem:
    """A file system in memory; starts with the given directories."""

    def __init__(self, directories: tuple[str, ...] = ()) -> None:
        self._dirs: set[str] = {""}
        self._files: dict[str, bytearray] = {}
        for d in directories:
            parts = normalise_path(d).split("/")
            for i in range(1, len(parts) + 1):
                self._dirs.add("/".join(parts[:i]))

    def _file(self, path: str) -> tuple[str, bytearray]:
        key = normalise_path(path)
        if key in self._dirs:
            raise FtpFsError(errno.EISDIR, path)
        data = self._files.get(key)
        if data is None:
            raise FtpFsError(errno.ENOENT, path)
        return key, data

    def _need_parent(self, key: str, path: str) -> None:
        parent = _parent(key)
        if parent in self._files:
            raise FtpFsError(errno.ENOTDIR, path)
        if parent not in self._dirs:
            raise FtpFsError(errno.ENOENT, path)

    def stat(self, path: str) -> Entry | None:
        key = normalise_path(path)
        name = key.rpartition("/")[2]
        if key in self._dirs:
            return Entry(name, True, 0)
        if key in self._files:
            return Entry(name, False, len(self._files[key]))
        return None

    def read(self, path: str, offset: int, size: int) -> bytes:
        _, data = self._file(path)
        return bytes(data[offset:offset + size])

    def create(self, path: str, *, truncate: bool) -> None:
        key = normalise_path(path)
        if key in self._dirs:
            raise FtpFsError(errno.EISDIR, path)
        if key not in self._files:
            if not truncate:
                raise FtpFsError(errno.ENOENT, path)
            self._need_parent(key, path)
            self._files[key] = bytearray()
        elif truncate:
            self._files[key] = bytearray()

    def write(self, path: str, offset: int, data: bytes) -> None:
        _, content = self._file(path)
        end = offset + len(data)
        grow = max(0, end - len(content))
        if grow and sum(map(len, self._files.values())) + grow > _MAX_TOTAL_BYTES:
            raise FtpFsError(errno.ENOSPC, path)
        if offset > len(content):
            content.extend(bytes(offset - len(content)))
        content[offset:end] = data

    def mkdir(self, path: str) -> None:
        key = normalise_path(path)
        if key in self._dirs or key in self._files:
            raise FtpFsError(errno.EEXIST, path)
        self._need_parent(key, path)
        self._dirs.add(key)

    def remove(self, path: str) -> None:
        key = normalise_path(path)
        if key in self._files:
            del self._files[key]
            return
        if key not in self._dirs or key == "":
            raise FtpFsError(errno.ENOENT if key else errno.EACCES, path)
        prefix = key + "/"
        if any(k.startswith(prefix) for k in (*self._dirs, *self._files)):
            raise FtpFsError(errno.ENOTEMPTY, path)
        self._dirs.discard(key)

    def rename(self, old: str, new: str) -> None:
        src, dst = normalise_path(old), normalise_path(new)
        if self.stat(old) is None or src == "":
            raise FtpFsError(errno.ENOENT, old)
        if self.stat(new) is not None:
            raise FtpFsError(errno.EEXIST, new)
        self._need_parent(dst, new)
        if src in self._files:
            self._files[dst] = self._files.pop(src)
            return
        moved = {k for k in self._dirs if k == src or k.startswith(src + "/")}
        self._dirs = (self._dirs - moved) | {dst + k[len(src):] for k in moved}
        for k in [k for k in self._files if k.startswith(src + "/")]:
            self._files[dst + k[len(src):]] = self._files.pop(k)

    def listdir(self, path: str) -> list[Entry]:
        key = normalise_path(path)
        if key in self._files:
            raise FtpFsError(errno.ENOTDIR, path)
        if key not in self._dirs:
            raise FtpFsError(errno.ENOENT, path)
        prefix = key + "/" if key else ""
        entries = [Entry(d[len(prefix):], True, 0) for d in self._dirs
                   if d and d.startswith(prefix) and "/" not in d[len(prefix):]]
        entries += [Entry(f[len(prefix):], False, len(data)) for f, data in self._files.items()
                    if f.startswith(prefix) and "/" not in f[len(prefix):]]
        return sorted(entries)


class DirectoryFileSystem:
    """A real directory (created if missing) as the root, with the given subdirectories."""

    def __init__(self, root: Path, directories: tuple[str, ...] = ()) -> None:
        self.root = root.resolve()
        self.root.mkdir(parents=True, exist_ok=True)
        for d in directories:
            self._path(d).mkdir(parents=True, exist_ok=True)

    def _path(self, path: str) -> Path:
        key = normalise_path(path)
        return self.root / key if key else self.root

    @staticmethod
    def _os(exc: OSError, path: str) -> FtpFsError:
        return FtpFsError(exc.errno or errno.EIO, path)

    def stat(self, path: str) -> Entry | None:
        target = self._path(path)
        if target.is_symlink() or not target.exists():
            return None
        return Entry(target.name, target.is_dir(), 0 if target.is_dir() else target.stat().st_size)

    def read(self, path: str, offset: int, size: int) -> bytes:
        try:
            with self._path(path).open("rb") as f:
                f.seek(offset)
                return f.read(size)
        except OSError as exc:
            raise self._os(exc, path) from exc

    def create(self, path: str, *, truncate: bool) -> None:
        try:
            with self._path(path).open("wb" if truncate else "r+b"):
                pass
        except OSError as exc:
            raise self._os(exc, path) from exc

    def write(self, path: str, offset: int, data: bytes) -> None:
        try:
            with self._path(path).open("r+b") as f:
                f.seek(offset)
                f.write(data)
        except OSError as exc:
            raise self._os(exc, path) from exc

    def mkdir(self, path: str) -> None:
        try:
            self._path(path).mkdir()
        except OSError as exc:
            raise self._os(exc, path) from exc

    def remove(self, path: str) -> None:
        target = self._path(path)
        try:
            if target == self.root:
                raise FtpFsError(errno.EACCES, path)
            if target.is_dir():
                target.rmdir()
            else:
                target.unlink()
        except OSError as exc:
            raise self._os(exc, path) from exc

    def rename(self, old: str, new: str) -> None:
        src, dst = self._path(old), self._path(new)
        try:
            if dst.exists():
                raise FtpFsError(errno.EEXIST, new)
            src.rename(dst)
        except OSError as exc:
            raise self._os(exc, old) from exc

    def listdir(self, path: str) -> list[Entry]:
        try:
            children = list(self._path(path).iterdir())
        except OSError as exc:
            raise self._os(exc, path) from exc
        return sorted(Entry(c.name, c.is_dir(), 0 if c.is_dir() else c.stat().st_size)
                      for c in children if not c.is_symlink())
