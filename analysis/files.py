"""Writing result files so that a reader (or a killed process) never sees half a file.

Every result, table, archive and FMU the project writes goes through
:func:`atomic_path`: written under a temporary sibling name, then renamed
into place. (``fmu/build.py`` uses it too, at install time: this module needs
the standard library only.)
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def umask_mode(mode: int = 0o666) -> int:
    """``mode`` less the process's umask: what ``open`` or ``mkdir`` would give (mkstemp and mkdtemp give 0600/0700)."""
    return mode & ~_umask()


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@contextlib.contextmanager
def temporary_sibling(path: Path, folder: bool = False, suffix: str = "") -> Iterator[Path]:
    """A new temporary file (or, with ``folder``, folder) beside ``path``, hidden (``.name.XXXX``), with the umask's
    permissions as a plain ``open`` or ``mkdir`` would give it; removed when the block ends, unless it was renamed
    away meanwhile."""
    path = Path(path)
    if folder:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent))
        os.chmod(tmp, umask_mode(0o777))
    else:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
        os.fchmod(fd, umask_mode(0o666))
        os.close(fd)
        tmp = Path(name)
    try:
        yield tmp
    finally:
        if os.path.lexists(tmp):
            _remove(tmp)


@contextlib.contextmanager
def atomic_path(path: Path, folder: bool = False, suffix: str = "") -> Iterator[Path]:
    """A temporary sibling of ``path`` to write (a file, or with ``folder`` a folder), renamed onto ``path`` when the
    block ends and removed if it raises: readers never see half a result, and a failed write leaves none.

    A folder replaces the folder at ``path``, if any (which is removed first).
    """
    path = Path(path)
    with temporary_sibling(path, folder, suffix) as tmp:
        yield tmp
        if folder and path.is_dir():
            shutil.rmtree(path)
        os.replace(tmp, path)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def unwritable_reason(folder: Path) -> str | None:
    """Why nothing can be written into ``folder`` (or into the folder that would hold it), or None if it can.

    It writes and removes a probe file, so it answers as the write itself
    would (root on a read-only mount, ACLs), not as the permission bits say.
    A folder that does not exist yet is judged by its nearest existing parent.
    """
    folder = Path(folder)
    probe = folder
    while not os.path.lexists(probe) and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is not a folder"
    try:
        fd, name = tempfile.mkstemp(prefix=".probe-", dir=probe)
    except OSError as exc:
        return f"{probe} is not writable ({exc.strerror})"
    os.close(fd)
    os.unlink(name)
    return None
