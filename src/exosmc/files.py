"""Output files that appear whole or not at all, and result directories that say whether they are
complete.

- :func:`atomic_path` / :func:`write_text` / :func:`write_bytes`: a file is written under a
  temporary name in the same directory, flushed, fsynced and renamed over the target; on any error
  (a full disk, an interrupt) the temporary file is removed and the target is left as it was.
- :func:`mark_complete` writes ``COMPLETE.json`` last, listing every file of the directory with
  its size and SHA-256 digest; :func:`is_complete` checks the sizes, :func:`check_complete` the
  contents too.
- :class:`ResultDirectory`: one process at a time claims an output directory (an ``flock`` on a
  lock file beside it; a second writer gets :class:`OutputBusy` with the holder's pid), writes
  into a fresh staging directory, and swaps it in only when it is complete. An interrupted run
  keeps what it finished in ``<out>.incomplete/`` and leaves an earlier result in ``<out>``
  untouched, so stale and new files never mix.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import shutil
import time
from pathlib import Path

from exosmc.interrupts import checkpoint

#: Written last into a finished result directory.
COMPLETE = "COMPLETE.json"
#: Written into what an interrupted run kept.
INCOMPLETE = "INCOMPLETE.json"
#: Files that mark a directory as an exosmc result (also those of earlier versions).
RESULT_MARKERS = (COMPLETE, INCOMPLETE, "summary.json", "run.json", "sweep_settings.toml")


class OutputBusy(RuntimeError):
    """Another process is writing the same output directory.

    Attributes
    ----------
    path : Path
    pid : int or None
        The holder's process id, as it wrote it in the lock file.
    """

    def __init__(self, path: Path, pid: int | None):
        holder = f"process {pid}" if pid else "another process"
        super().__init__(f"{path}: {holder} is writing this output directory; wait for it or choose another --out")
        self.path, self.pid = path, pid


class OutputRefused(RuntimeError):
    """The output directory exists and holds something that is not an exosmc result."""


def _fsync_directory(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path`` (same suffix); on success it is fsynced and renamed
    onto ``path``, on any exception it is removed and ``path`` is unchanged."""
    checkpoint()  # a safe point: nothing of this file is written yet
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_directory(path.parent)


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` whole or not at all; returns the path."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
    return Path(path)


def write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def _listing(directory: Path) -> dict[str, int]:
    return {str(p.relative_to(directory)): p.stat().st_size for p in sorted(directory.rglob("*"))
            if p.is_file() and p.name not in (COMPLETE, INCOMPLETE)}


def file_digest(path) -> str:
    """SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def mark_complete(directory, **extra) -> Path:
    """Write ``COMPLETE.json`` into ``directory``, last: every other file with its size and its
    SHA-256 digest (``sha256``), and ``extra``."""
    directory = Path(directory)
    listing = _listing(directory)
    record = {"complete": True, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **extra, "files": listing,
              "sha256": {name: file_digest(directory / name) for name in listing}}
    return write_text(directory / COMPLETE, json.dumps(record, indent=2) + "\n")


def is_complete(directory) -> bool:
    """True when ``directory`` holds a ``COMPLETE.json`` whose every listed file exists with its
    size (a quick look; :func:`check_complete` also compares every file's content)."""
    directory = Path(directory)
    try:
        record = json.loads((directory / COMPLETE).read_text())
        return record.get("complete") is True and all(
            (directory / name).stat().st_size == size for name, size in record["files"].items())
    except (OSError, ValueError, KeyError, AttributeError, TypeError):
        return False


def check_complete(directory) -> None:
    """Check that ``directory`` is whole and unchanged since it was marked complete: every file
    ``COMPLETE.json`` lists is there with its size and its SHA-256 digest.

    Raises
    ------
    ValueError
        Naming the file that is missing, of another size or of other content (or the marker
        that is missing, unreadable, or without digests: written before exosmc recorded them).
    """
    directory = Path(directory)
    marker = directory / COMPLETE
    try:
        record = json.loads(marker.read_text())
        files, digests = record["files"], record.get("sha256")
        if record.get("complete") is not True or not isinstance(files, dict):
            raise ValueError
    except FileNotFoundError:
        raise ValueError(f"{directory}: not a complete result ({COMPLETE} is missing: an interrupted save)") from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        raise ValueError(f"{marker}: not a valid completion marker") from None
    if not isinstance(digests, dict) or set(digests) != set(files):
        raise ValueError(f"{marker}: lists no content digests (written by an earlier exosmc): its files cannot be "
                         "checked")
    for name, size in files.items():
        path = directory / name
        try:
            actual = path.stat().st_size
        except OSError:
            raise ValueError(f"{path}: listed in {COMPLETE} but missing") from None
        if actual != size:
            raise ValueError(f"{path}: {actual} bytes where {COMPLETE} lists {size}: changed since it was saved")
        if file_digest(path) != digests[name]:
            raise ValueError(f"{path}: its content differs from what was saved (SHA-256 in {COMPLETE})")


def clear_marker(directory) -> None:
    """Remove ``COMPLETE.json`` before rewriting a directory in place, so that it never passes for
    complete while it is being rewritten."""
    with contextlib.suppress(FileNotFoundError):
        (Path(directory) / COMPLETE).unlink()


def _read_pid(lock: Path) -> int | None:
    try:
        return int(lock.read_text().strip() or 0) or None
    except (OSError, ValueError):
        return None


_HELD: set[int] = set()  # descriptors of the locks this process holds


def claim(out: Path) -> int:
    """Take ``out``'s lock (an exclusive ``flock`` on ``.<name>.lock`` beside it) for this process,
    the pid written in it; the descriptor, for :func:`release`.

    The lock is this process's alone: a forked child (a pool worker) closes its copy of the
    descriptor at once, so that workers orphaned by a driver killed with SIGKILL cannot keep the
    directory claimed.

    Raises
    ------
    OutputBusy
        If another process holds it (with that process's pid, when it wrote one).
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    lock = out.parent / f".{out.name}.lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        os.close(fd)  # the holder's pid stays in the file
        if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise OutputBusy(out, _read_pid(lock)) from None
        raise
    _HELD.add(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    except BaseException:
        release(fd)
        raise
    return fd


def release(fd: int) -> None:
    """Give up a lock taken by :func:`claim` (its pid cleared)."""
    _HELD.discard(fd)
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


def _close_held_in_child() -> None:
    # Close, never unlock: flock(LOCK_UN) on the child's copy would release the parent's lock.
    for fd in list(_HELD):
        with contextlib.suppress(OSError):
            os.close(fd)
    _HELD.clear()


os.register_at_fork(after_in_child=_close_held_in_child)


class ResultDirectory:
    """Claim ``out``, write into a fresh staging directory, swap it in when complete.

    Use as ``with ResultDirectory(out) as staging: ...write into staging...``. On a normal exit the
    staging directory gets ``COMPLETE.json`` and replaces ``out``; on an exception (an interrupt
    included) what was written is kept in ``<out>.incomplete/`` with ``INCOMPLETE.json`` saying why,
    and ``out`` is left as it was.

    Raises
    ------
    OutputBusy
        If another process holds ``out``.
    OutputRefused
        If ``out`` exists and is not an exosmc result directory (it would be replaced).
    OSError
        If the directory cannot be created or written (before any work is done).
    """

    def __init__(self, out, **marker):
        self.out = Path(out).absolute()
        self.marker = marker
        self.kept: Path | None = None

    def __enter__(self) -> Path:
        out = self.out
        if out.exists() and (not out.is_dir() or (any(out.iterdir()) and
                                                  not any((out / m).exists() for m in RESULT_MARKERS))):
            raise OutputRefused(f"{out}: exists and is not an exosmc result directory (it would be replaced); "
                                "choose another --out")
        self._fd = claim(out)
        self.staging = out.parent / f".{out.name}.partial-{os.getpid()}"
        shutil.rmtree(self.staging, ignore_errors=True)
        try:
            self.staging.mkdir()
        except BaseException:
            self._release()
            raise
        return self.staging

    def __exit__(self, kind, error, traceback) -> bool:
        try:
            if kind is None:
                try:
                    mark_complete(self.staging, **self.marker)
                    self._swap_in()
                except BaseException as failure:  # a full disk at the very end: keep, then say so
                    self._keep_incomplete(failure)
                    raise
            else:
                self._keep_incomplete(error)
        finally:
            self._release()
        return False

    def _swap_in(self) -> None:
        out = self.out
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        if out.exists():
            os.rename(out, old)
        os.rename(self.staging, out)
        _fsync_directory(out.parent)
        shutil.rmtree(old, ignore_errors=True)

    def _keep_incomplete(self, error) -> None:
        if not any(self.staging.rglob("*")):
            shutil.rmtree(self.staging, ignore_errors=True)
            return
        reason = type(error).__name__ + (f": {error}" if str(error) else "")
        with contextlib.suppress(OSError):
            write_text(self.staging / INCOMPLETE, json.dumps({"complete": False, "reason": reason,
                                                             "files": _listing(self.staging)}, indent=2) + "\n")
        kept = self.out.with_name(self.out.name + ".incomplete")
        shutil.rmtree(kept, ignore_errors=True)
        with contextlib.suppress(OSError):
            os.rename(self.staging, kept)
            self.kept = kept

    def _release(self) -> None:
        release(self._fd)
