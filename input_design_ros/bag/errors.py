"""The errors the bag package raises: one base class so callers can catch them all."""

from __future__ import annotations


class BagError(ValueError):
    """A bag cannot be written or read as asked: unknown type, not a bag, bad metadata, ..."""


class BagExistsError(BagError):
    """The bag folder to record into exists already; a recording is never overwritten."""

    def __init__(self, path: str) -> None:
        super().__init__(
            f"bag folder {path} exists already; not overwriting a recording: "
            "choose a new output path or move the old bag away"
        )
        self.path = path


class BagWriteError(BagError):
    """The disk refused a write (ENOSPC, EIO, ...); the recording stops, what was on disk stays.

    ``errno`` is the OS error number (or None), ``path`` the file that failed.
    """

    def __init__(self, path: str, error: OSError) -> None:
        reason = error.strerror or str(error)
        code = f" (errno {error.errno})" if error.errno is not None else ""
        super().__init__(
            f"cannot write bag file {path}: {reason}{code}; recording stopped, "
            "messages written before this are kept"
        )
        self.path = path
        self.errno = error.errno
