"""pybullet, imported and connected quietly, and a client that belongs to one env only.

:func:`filtered_fd_output` redirects the C-level file descriptors around pybullet's import and connect and writes
back every line but its banners. :class:`OwnedClient` is the one connection of one
:class:`grasp_env.sim.world.Simulation` and refuses to be copied or pickled (a copy would drive, and on garbage
collection disconnect, the original's server). Every grasp_env module imports pybullet and ``BulletClient`` from
here. Why: docs/design/simulation.md.
"""

from __future__ import annotations

import ctypes
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NoReturn

#: The lines pybullet writes on its own: the banner when imported, the argument echo when connecting.
IMPORT_BANNER = "pybullet build time:"
CONNECT_ECHO = "argv[0]="


def _c_library() -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(None)
    except (OSError, TypeError):  # no C library handle to flush through (e.g. on Windows)
        return None


_LIBC = _c_library()


def _flush_c_streams() -> None:
    """Flushes C stdio buffers, so that output buffered while redirected lands where it was redirected."""
    if _LIBC is not None:
        _LIBC.fflush(None)


@contextmanager
def filtered_fd_output(fd: int, dropped_prefixes: tuple[str, ...]) -> Iterator[None]:
    """Inside the block, everything the process writes to file descriptor ``fd`` (C code included) goes to a
    temporary file; on leaving (on an error too) ``fd`` is restored and every line of it that does not start
    with one of ``dropped_prefixes`` is written back to ``fd``. Without a usable ``fd`` it does nothing."""
    stream = {1: sys.stdout, 2: sys.stderr}.get(fd)
    if stream is not None:
        stream.flush()
    try:
        saved = os.dup(fd)
    except OSError:  # no such descriptor (e.g. pythonw): nothing to quiet
        yield
        return
    with tempfile.TemporaryFile() as capture:
        _flush_c_streams()
        os.dup2(capture.fileno(), fd)
        try:
            yield
        finally:
            if stream is not None:
                stream.flush()
            _flush_c_streams()
            os.dup2(saved, fd)
            os.close(saved)
            capture.seek(0)
            kept = [
                line
                for line in capture.read().splitlines(keepends=True)
                if not line.lstrip().decode(errors="replace").startswith(dropped_prefixes)
            ]
            if kept:
                os.write(fd, b"".join(kept))


with filtered_fd_output(2, (IMPORT_BANNER,)):
    import pybullet
    from pybullet_utils.bullet_client import BulletClient


class OwnedClient(BulletClient):
    """A ``BulletClient`` connected quietly, that cannot be copied or pickled (see the module docstring).

    :param connection_mode: ``pybullet.DIRECT`` or ``pybullet.GUI``.
    """

    def __init__(self, connection_mode: int) -> None:
        with filtered_fd_output(1, (CONNECT_ECHO,)):
            super().__init__(connection_mode=connection_mode)
        if self._client < 0:
            raise RuntimeError(f"pybullet could not start a physics server (connection mode {connection_mode})")

    @property
    def client_id(self) -> int:
        """pybullet's number of this connection (-1 once disconnected)."""
        return self._client

    def _refuse_copy(self, *args: object) -> NoReturn:
        raise TypeError(
            "a pybullet client cannot be copied or pickled: the copy would drive (and, when "
            "garbage-collected, disconnect) the same physics server; copy the env instead, "
            "or make a new one with gymnasium.make"
        )

    __copy__ = __deepcopy__ = __reduce_ex__ = __reduce__ = _refuse_copy


__all__ = ["CONNECT_ECHO", "IMPORT_BANNER", "BulletClient", "OwnedClient", "filtered_fd_output", "pybullet"]
