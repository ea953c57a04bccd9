"""Output folders: a run owns its folder, and what it writes is whole or absent.

`OwnedFolder` takes a folder for one run (or one batch): it creates it, refuses it when another
process holds it (an flock on a lock file that names the holder's pid: the kernel releases it
when the holder dies, however it dies, so a lock of a killed run is never mistaken for a live
one), and refuses it, or clears the earlier run's files from it, when an earlier run wrote there.
The lock file is removed when the run ends; one left behind marks a run that was killed.

`write_json` writes through a temporary file and a rename: a full disk or a kill mid-write
leaves the old file or none, never half of one.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import CosimError


class FolderError(CosimError):
    """An output folder that cannot be used: in use, holding an earlier run, not writable."""


class OutputError(Exception):
    """A file of the run's output cannot be written (a full disk, a folder that became
    read-only): says which file and why."""

    def __init__(self, path: str | Path, error: OSError, note: str | None = None):
        self.path, self.error = Path(path), error
        super().__init__(f"cannot write {path}: {error.strerror or error}"
                         + (f" (the run had stopped: {note})" if note else ""))


def write_json(path: str | Path, data: Any) -> None:
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with temporary.open("w") as f:
            f.write(json.dumps(data, indent=2) + "\n")
        os.replace(temporary, path)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        raise OutputError(path, error) from None


class OwnedFolder:
    """`with OwnedFolder(path, earlier_files, overwrite):` the folder is this process's.

    `earlier_files` are the names a run of this kind writes; when some are there already the
    folder is refused (FolderError), or, with `overwrite`, those (and only those) are removed
    first. Bad folders (a file, under a file, not writable, a name too long) are FolderErrors
    naming the folder; nothing is written into a refused folder."""

    def __init__(self, path: str | Path, earlier_files: Sequence[str] = (), overwrite: bool = False,
                 lock_name: str = "run.lock", hint: str = "give --overwrite to replace it, or another --out"):
        self.path, self.earlier_files, self.overwrite = Path(path), tuple(earlier_files), overwrite
        self.lock = self.path / lock_name
        self.hint = hint
        self._fd: int | None = None

    def _refuse(self, problem: str) -> FolderError:
        return FolderError(f"output folder {self.path}: {problem}")

    def __enter__(self) -> "OwnedFolder":
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise self._refuse("is a file, expected a folder") from None
        except NotADirectoryError:
            raise self._refuse("lies under a file, expected a folder") from None
        except OSError as error:
            raise self._refuse(f"cannot be created: {error.strerror}") from None
        self._fd = self._take_lock()
        try:
            killed = os.fstat(self._fd).st_size > 0  # a pid left by a holder that is gone
            earlier = [name for name in self.earlier_files if (self.path / name).exists()]
            if earlier and not self.overwrite:
                what = "a killed run" if killed else "an earlier run"
                raise self._refuse(f"holds {what} ({', '.join(earlier)}); {self.hint}")
            for name in earlier:
                target = self.path / name
                if target.is_dir() and not target.is_symlink():
                    shutil.rmtree(target)
                else:
                    target.unlink()
            os.ftruncate(self._fd, 0)
            os.write(self._fd, f"{os.getpid()}\n".encode())
        except BaseException:
            self._release()
            raise
        return self

    def _take_lock(self) -> int:
        while True:
            try:
                fd = os.open(self.lock, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as error:
                raise self._refuse(f"cannot be written: {error.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                if error.errno in (errno.EWOULDBLOCK, errno.EACCES):
                    raise self._refuse(f"is in use by another run (process {holder}, {self.lock}); "
                                       "wait for it to end, or choose another --out") from None
                raise
            try:  # the holder may have finished and removed the file between our open and flock
                if os.stat(self.lock).st_ino == os.fstat(fd).st_ino:
                    return fd
            except FileNotFoundError:
                pass
            os.close(fd)

    def _release(self) -> None:
        if self._fd is not None:
            try:
                self.lock.unlink()
            except OSError:  # gone already, or the folder became read-only: the lock is released anyway
                pass
            os.close(self._fd)
            self._fd = None

    def __exit__(self, *exc) -> None:
        self._release()
