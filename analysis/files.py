"""Writing result files so that a reader (or a killed process) never leaves half a file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def umask_mode(mode: int = 0o666) -> int:
    """``mode`` less the process's umask: what ``open`` or ``mkdir`` would give (mkstemp and mkdtemp give 0600/0700)."""
    return mode & ~_umask()


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename: readers never see half a file.

    The file gets the umask's permissions, as a plain ``open`` would give it.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, umask_mode(0o666))
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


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
