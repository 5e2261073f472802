"""Atomic file replacement: a file appears under its final name complete, or not at all.

The writer fills a temporary file in the destination's own directory (so the
final rename never crosses a file system), the data are flushed to disk with
``fsync``, and ``os.replace`` swaps the name in one step (POSIX ``rename(2)``
is atomic). A crash or an exception before the swap leaves the previous file
under the final name untouched; the temporary file is removed on an exception.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path

from ..errors import SnapshotError

__all__ = ["as_path", "atomic_path"]


def as_path(path, where: str) -> Path:
    """``path`` (str or os.PathLike) as a Path; anything else is a SnapshotError naming ``path``."""
    if not isinstance(path, (str, os.PathLike)):
        raise SnapshotError(f"{where}: path must be a str or os.PathLike, got {type(path).__name__} {path!r}")
    return Path(path)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on a clean exit it replaces ``path`` durably.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "out.txt") as tmp:
    ...     _ = tmp.write_text("done")
    >>> (d / "out.txt").read_text(), sorted(p.name for p in d.iterdir())
    ('done', ['out.txt'])
    """
    final = Path(path)
    tmp = final.with_name(f".{final.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp")
    # O_EXCL: never clobber another writer's file; mode 0o666 under the umask, as open() would give
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        with open(tmp, "rb") as f:  # fsync flushes the file's data whichever descriptor asks
            os.fsync(f.fileno())
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dir_fd = os.open(final.parent, os.O_RDONLY)
    try:  # make the rename itself durable
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
