"""How every script reports errors: a user's mistake as one line, a bug with its traceback.

:func:`run_script` calls ``main()`` and exits with what it returns; a user error (a
:class:`grasp_env.errors.UserError`, a ValueError or TypeError inside :func:`checking_input`, an OSError about a
path or the disk) is printed as ``error: <message>`` with exit status 2, Ctrl-C as one line saying how to go on
with exit status 130; anything else propagates with its traceback, and so does a user error when ``GRASP_DEBUG``
is set. What counts as a user error and why: docs/design/cli.md.
"""

from __future__ import annotations

import errno
import os
import sys
from argparse import ArgumentParser
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import NoReturn

from grasp_env.collection.workers import BACKENDS
from grasp_env.errors import UserError
from grasp_env.validate import check_int

USER_ERROR_STATUS = 2
#: The exit status of a script stopped by Ctrl-C (128 + SIGINT, what a shell reports for it).
INTERRUPTED_STATUS = 130
DEBUG_VARIABLE = "GRASP_DEBUG"
#: OSError classes that name a path the user gave (also when raised with a message only).
PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError, FileExistsError)
#: errno values of an OSError about the user's paths or disk (h5py raises a plain OSError with these).
USER_ERRNOS = frozenset(
    {
        errno.ENOENT,
        errno.EISDIR,
        errno.ENOTDIR,
        errno.EACCES,
        errno.EPERM,
        errno.EEXIST,
        errno.ENAMETOOLONG,
        errno.ENOSPC,
        errno.EDQUOT,
        errno.EFBIG,
        errno.EROFS,
    }
)
#: errno values of a full disk (or quota): what is stored stays, and a rerun can go on once there is room.
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def is_debugging() -> bool:
    """Whether ``GRASP_DEBUG`` asks for tracebacks of user errors too."""
    return os.environ.get(DEBUG_VARIABLE, "") not in ("", "0")


def os_error_message(error: OSError) -> str:
    """``<path>: <reason>`` (``<reason> (<details>)`` without a path) in words, without ``[Errno N]``."""
    if error.errno is None:  # raised with a message only, e.g. FileNotFoundError("no checkpoint at x.pt")
        return str(error)
    reason = os.strerror(error.errno)
    reason = reason[:1].lower() + reason[1:]
    if error.filename is not None:
        where = os.fsdecode(error.filename)
        if error.filename2 is not None:
            where += f" -> {os.fsdecode(error.filename2)}"
        return f"{where}: {reason}"
    details = error.strerror if error.strerror and error.strerror != os.strerror(error.errno) else ""
    return f"{reason} ({' '.join(details.split())})" if details else reason  # h5py's details span lines


def user_error_message(error: BaseException) -> str | None:
    """The one-line message of a user error (see the module docstring); None for anything else."""
    if isinstance(error, UserError):
        return str(error)
    if isinstance(error, OSError) and (isinstance(error, PATH_ERRORS) or error.errno in USER_ERRNOS):
        return os_error_message(error)
    return None


@contextmanager
def checking_input() -> Iterator[None]:
    """Inside, a ValueError or TypeError is about the arguments being checked: it comes out as a UserError with
    the same message (chained to the original). Keep the block to the checks, never the work."""
    try:
        yield
    except UserError:
        raise
    except (ValueError, TypeError) as error:
        raise UserError(str(error)) from error


def require_at_least(minimum: int, **options: int | None) -> None:
    """UserError naming the first option (as its flag ``--name-of-it``) whose value is below ``minimum``; a None
    value (an option left out) is not checked."""
    for name, value in options.items():
        if value is not None:
            check_int(f"--{name.replace('_', '-')}", value, minimum, error=UserError)


def run_script(main: Callable[[], int | None], interrupted: str = "interrupted") -> NoReturn:
    """``sys.exit(main())``, with a user error printed as ``error: <message>`` and exit status 2, and Ctrl-C
    (KeyboardInterrupt) as the one line ``interrupted`` (what is kept and how to go on) and exit status 130; with
    ``GRASP_DEBUG`` set, both keep their tracebacks."""
    try:
        status = main()
    except KeyboardInterrupt:
        if is_debugging():
            raise
        sys.stdout.flush()
        print(f"\n{interrupted}", file=sys.stderr)  # on a line of its own, after the terminal's ^C
        sys.exit(INTERRUPTED_STATUS)
    except Exception as error:
        message = user_error_message(error)
        if message is None or is_debugging():
            raise
        sys.stdout.flush()
        print(f"error: {message}", file=sys.stderr)
        sys.exit(USER_ERROR_STATUS)
    sys.exit(status or 0)


def add_pool_arguments(parser: ArgumentParser, workers: int = 2) -> None:
    """The worker pool's options (:func:`grasp_env.collection.workers.open_pool`): ``--workers``, ``--backend``, ``--address``."""
    parser.add_argument("--workers", type=int, default=workers, help="env workers, each with its own env (0: here)")
    parser.add_argument(
        "--backend",
        default="local",
        choices=list(BACKENDS),
        help="local: worker processes here; ray: actors on a Ray cluster",
    )
    parser.add_argument("--address", help="the Ray cluster to join ('auto', host:6379); none starts a local one")
