"""An exclusive lock held by the operating system on an open file (issue 13).

``fcntl.flock`` on POSIX, ``msvcrt.locking`` on Windows.  The kernel drops the lock the moment
the holding process ends, however it ends (exit, crash, SIGKILL), so there is never a stale lock
to clean up: no process id is written and nothing is probed.  The lock file itself stays (an
empty file; removing it while another process waits on it would let two processes lock two
different files).  The descriptor is not inherited by child processes (Python's default), so
worker processes never keep a lock alive after their parent died.
"""

import os

__all__ = ["FileLock", "LockHeld"]


class LockHeld(Exception):
    """Another process holds the lock."""


if os.name == "nt":
    import msvcrt

    def _try_lock(fd):
        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # one byte at offset 0 (the file may be empty)
        except OSError:
            return False
        return True

    def _unlock(fd):
        os.lseek(fd, 0, os.SEEK_SET)
        msvcrt.locking(fd, msvcrt.LK_UNLCK, 1)
else:
    import fcntl

    def _try_lock(fd):
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True

    def _unlock(fd):
        fcntl.flock(fd, fcntl.LOCK_UN)


class FileLock:
    """``with FileLock(path):`` holds an exclusive lock on ``path`` (created if missing) or raises
    :class:`LockHeld` at once when another process holds it.  Not re-entrant: a second
    ``FileLock`` on the same path in the same process is refused too (POSIX flock locks belong to
    the open file, not to the process)."""

    def __init__(self, path):
        self.path = os.fspath(path)
        self.fd = None

    def acquire(self):
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)  # OSError (read-only folder, ...) to the caller
        try:
            if not _try_lock(fd):
                raise LockHeld(self.path)
        except BaseException:
            os.close(fd)
            raise
        self.fd = fd
        return self

    def release(self):
        if self.fd is not None:
            fd, self.fd = self.fd, None
            try:
                _unlock(fd)
            finally:
                os.close(fd)

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
        return False
