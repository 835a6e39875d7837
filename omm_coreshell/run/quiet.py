"""Third-party chatter kept off stdout: what C code prints there goes to the log instead.

mdtraj's DCD reader (VMD's molfile plugin, in C) prints two lines to the process's standard output
every time it opens a trajectory (``dcdplugin) detected standard 32-bit DCD file of native
endianness``), which no Python setting silences and which would mix into a command's output.
:func:`keep_off_stdout` points file descriptor 1 at a temporary file while such code runs, then
logs what was caught at DEBUG (``omm-coreshell --verbose`` shows it) on the ``omm_coreshell`` logger
passed; :func:`keep_off_stdout_iter` does so for each step of an iterator (``mdtraj.iterload``), so
that the loop's own prints are untouched.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator

__all__ = ["keep_off_stdout", "keep_off_stdout_iter"]

log = logging.getLogger(__name__)


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers (a file or pipe stdout is block-buffered in C)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # pragma: no cover - no C library by that name (Windows)
        pass


@contextlib.contextmanager
def keep_off_stdout(logger: logging.Logger | None = None, what: str = "mdtraj"):
    """Within the block, what anything prints to file descriptor 1 is logged at DEBUG instead.

    Parameters
    ----------
    logger : logging.Logger, optional
        Where the lines go; default this module's logger.
    what : str, default "mdtraj"
        Who printed them, put before each line.

    Notes
    -----
    File descriptor 1 is the whole process's: Python's own ``print`` inside the block (from any thread)
    is caught too, so keep the block to the third-party call.  Where descriptor 1 cannot be duplicated
    (no standard output at all), the block runs as it is.
    """
    logger = logger or log
    try:
        sys.stdout.flush()
    except (AttributeError, ValueError):  # a closed or missing sys.stdout
        pass
    _flush_c_stdio()
    try:
        saved = os.dup(1)
    except OSError:
        yield
        return
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 1)
        try:
            yield
        finally:
            _flush_c_stdio()
            os.dup2(saved, 1)
            os.close(saved)
            caught.seek(0)
            for line in caught.read().decode(errors="replace").splitlines():
                if line.strip():
                    logger.debug("%s: %s", what, line)


def keep_off_stdout_iter(
    items: Iterable, logger: logging.Logger | None = None, what: str = "mdtraj"
) -> Iterator:
    """Yield the items of ``items``, each ``next`` under :func:`keep_off_stdout`.

    Parameters
    ----------
    items : iterable
        A lazy reader, such as ``mdtraj.iterload(...)`` (which opens its file at the first ``next``).
    logger : logging.Logger, optional
        As for :func:`keep_off_stdout`.
    what : str, default "mdtraj"
        As for :func:`keep_off_stdout`.

    Yields
    ------
    object
        The items, unchanged.
    """
    it = iter(items)
    while True:
        with keep_off_stdout(logger, what):
            try:
                item = next(it)
            except StopIteration:
                return
        yield item
