"""What the scripts show their user: an error as one line, the progress of a long stage as a bar or as lines.

:func:`run_script` calls ``main()`` and exits with what it returns; a user error (a
:class:`grasp_env.errors.UserError`, a ValueError or TypeError inside :func:`checking_input`, an OSError about a
path or the disk) is printed as ``error: <message>`` with exit status 2, Ctrl-C as one line saying how to go on
with exit status 130; anything else propagates with its traceback, and so does a user error when ``GRASP_DEBUG``
is set. What counts as a user error and why: docs/design/cli.md.

:func:`open_progress` gives the :class:`Progress` of a long stage (collecting, training) for ``total`` units of
work. Where it goes is the caller's ``show``: ``True`` is stderr, as a tqdm bar when stderr is a terminal and as
plain lines otherwise (a file or a pipe, where a bar's carriage-return frames pile up by the hundred); a callable
takes the plain lines (a run's log); ``False`` shows nothing. A plain line says what is done, the rate and the time
left::

    grasps.h5: 340/2000 trials (17%), 11.3 trials/s, 2m27s left, success 0.245

and comes at most every :data:`MIN_INTERVAL_S` (10 s) as the work advances and at least every
:data:`MAX_INTERVAL_S` (30 s) while the stage runs, also when nothing advanced (a slow item), so that a log shows
the stage alive. A stage shorter than the first interval prints nothing; one that printed a line ends with a line
of its total.
"""

from __future__ import annotations

import errno
import os
import sys
import threading
import time
from argparse import ArgumentParser
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn, TextIO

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
    """The worker pool's options (:func:`grasp_env.collection.workers.open_pool`): ``--workers``, ``--backend``,
    ``--address``."""
    parser.add_argument("--workers", type=int, default=workers, help="env workers, each with its own env (0: here)")
    parser.add_argument(
        "--backend",
        default="local",
        choices=list(BACKENDS),
        help="local: worker processes here; ray: actors on a Ray cluster",
    )
    parser.add_argument("--address", help="the Ray cluster to join ('auto', host:6379); none starts a local one")


# ----------------------------------------------------------------------------------------------------
# Progress

#: Where progress goes: True (stderr: a bar on a terminal, plain lines otherwise), False (nowhere), or a callable
#: that takes each plain line.
ShowProgress = bool | Callable[[str], None]
#: The shortest time between two plain lines while the work advances (s).
MIN_INTERVAL_S = 10.0
#: The longest time between two plain lines while the stage runs (s).
MAX_INTERVAL_S = 30.0


def duration(seconds: float) -> str:
    """``seconds`` as ``"45s"``, ``"3m05s"`` or ``"2h07m"``."""
    whole = max(round(seconds), 0)
    if whole < 60:
        return f"{whole}s"
    if whole < 3600:
        return f"{whole // 60}m{whole % 60:02d}s"
    return f"{whole // 3600}h{whole % 3600 // 60:02d}m"


def plural(unit: str) -> str:
    """``"trial"`` -> ``"trials"``, ``"batch"`` -> ``"batches"``."""
    return unit + ("es" if unit.endswith(("s", "x", "ch", "sh")) else "s")


class Progress:
    """The progress of one stage (see the module docstring); use it as a context manager or :meth:`close` it.

    :param total: the units of work of the stage (done ones included).
    :param desc: what the stage is, first on each line.
    :param unit: what one unit is (``"trial"``, ``"batch"``).
    :param initial: the units done before this run (a resumed collection); the rate counts this run's only.
    """

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.done = self.initial = initial
        self.note = ""

    def update(self, n: int = 1) -> None:
        """``n`` more units done."""
        self.done += n

    def add_total(self, n: int) -> None:
        """The stage got ``n`` more units of work (an extra scene)."""
        self.total += n

    def set_note(self, note: str) -> None:
        """A figure shown after the time left (``"success 0.245"``, ``"loss 0.113"``)."""
        self.note = note

    def close(self) -> None:
        """The stage ended."""

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class _Bar(Progress):
    """A tqdm bar on a terminal."""

    def __init__(self, total: int, desc: str, unit: str, initial: int, stream: TextIO, leave: bool) -> None:
        super().__init__(total, desc, unit, initial)
        from tqdm import tqdm

        self._bar = tqdm(
            total=total, initial=initial, desc=desc, unit=unit, file=stream, dynamic_ncols=True, leave=leave
        )

    def update(self, n: int = 1) -> None:
        super().update(n)
        self._bar.update(n)

    def add_total(self, n: int) -> None:
        super().add_total(n)
        self._bar.total = self.total
        self._bar.refresh()

    def set_note(self, note: str) -> None:
        super().set_note(note)
        self._bar.set_postfix_str(note, refresh=False)

    def close(self) -> None:
        self._bar.close()


class _Lines(Progress):
    """Plain lines handed to ``write``, at most every ``min_interval_s`` and at least every ``max_interval_s``."""

    def __init__(
        self,
        total: int,
        desc: str,
        unit: str,
        initial: int,
        write: Callable[[str], None],
        min_interval_s: float,
        max_interval_s: float,
    ) -> None:
        super().__init__(total, desc, unit, initial)
        self._write, self.min_interval_s, self.max_interval_s = write, min_interval_s, max_interval_s
        self._lock = threading.Lock()
        self._started = self._last = time.monotonic()
        self._lines = 0
        self._closed = threading.Event()
        self._heartbeat = threading.Thread(target=self._beat, name=f"progress of {desc}", daemon=True)
        self._heartbeat.start()

    def line(self, now: float | None = None) -> str:
        """The line that says where the stage is now."""
        elapsed = (time.monotonic() if now is None else now) - self._started
        rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
        share = f" ({100 * self.done / self.total:.0f}%)" if self.total > 0 else ""
        units = plural(self.unit)
        if rate > 0:
            speed = f"{rate:.3g} {units}/s, {duration(max(self.total - self.done, 0) / rate)} left"
        else:
            speed = f"none done in {duration(elapsed)}"
        return f"{self.desc}: {self.done}/{self.total} {units}{share}, {speed}" + (
            f", {self.note}" if self.note else ""
        )

    def _emit(self, now: float) -> None:  # with the lock held
        self._last = now
        self._lines += 1
        self._write(self.line(now))

    def update(self, n: int = 1) -> None:
        with self._lock:
            super().update(n)
            now = time.monotonic()
            if now - self._last >= self.min_interval_s:
                self._emit(now)

    def _beat(self) -> None:
        while True:
            with self._lock:
                wait = self._last + self.max_interval_s - time.monotonic()
            if self._closed.wait(max(wait, 0.01)):
                return
            with self._lock:
                now = time.monotonic()
                if not self._closed.is_set() and now - self._last >= self.max_interval_s:
                    self._emit(now)

    def close(self) -> None:
        with self._lock:
            if self._closed.is_set():
                return
            self._closed.set()
            if self._lines:  # a stage that said where it was says that it ended
                elapsed = time.monotonic() - self._started
                rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
                units = plural(self.unit)
                self._write(
                    f"{self.desc}: {self.done}/{self.total} {units} in {duration(elapsed)} "
                    f"({rate:.3g} {units}/s)" + (f", {self.note}" if self.note else "")
                )
        self._heartbeat.join()


def _writer(stream: TextIO) -> Callable[[str], None]:
    def write(line: str) -> None:
        print(line, file=stream, flush=True)

    return write


def open_progress(
    total: int,
    desc: str,
    unit: str,
    show: ShowProgress = True,
    *,
    initial: int = 0,
    stream: TextIO | None = None,
    leave: bool = True,
    min_interval_s: float | None = None,
    max_interval_s: float | None = None,
) -> Progress:
    """The progress of a stage of ``total`` units, shown as ``show`` says (see the module docstring).

    :param total: the units of work (done ones included).
    :param desc: what the stage is.
    :param unit: what one unit is, singular.
    :param show: True (``stream``: a bar on a terminal, plain lines otherwise), False (nothing) or a callable
        that takes the plain lines.
    :param initial: the units done before this run.
    :param stream: where ``show=True`` goes (default: stderr).
    :param leave: whether a bar stays on the terminal once the stage ends.
    :param min_interval_s: the shortest time between two plain lines while the work advances (None:
        :data:`MIN_INTERVAL_S`).
    :param max_interval_s: the longest time between two plain lines while the stage runs (None:
        :data:`MAX_INTERVAL_S`).
    :returns: the progress, to update and close.
    """
    min_interval_s = MIN_INTERVAL_S if min_interval_s is None else min_interval_s
    max_interval_s = MAX_INTERVAL_S if max_interval_s is None else max_interval_s
    if show is False:
        return Progress(total, desc, unit, initial)
    if callable(show):
        return _Lines(total, desc, unit, initial, show, min_interval_s, max_interval_s)
    out = sys.stderr if stream is None else stream
    if out.isatty():
        return _Bar(total, desc, unit, initial, out, leave)
    return _Lines(total, desc, unit, initial, _writer(out), min_interval_s, max_interval_s)
