"""Claiming what a program writes before it works: a finished result is never replaced without ``overwrite``, and
an output that cannot be written is refused before the work starts, not after it."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from grasp_env.errors import UserError


class OutputExistsError(UserError):
    """The output already holds a finished result and replacing it was not asked for."""


class OutputNotWritableError(UserError):
    """The output's folder cannot be created or written to."""


def check_writable_dir(folder: str | os.PathLike[str]) -> Path:
    """Create ``folder`` (and its parents) if needed and prove that a file can be written in it.

    :param folder: the folder a program will write to.
    :returns: the folder.
    :raises OutputNotWritableError: when it is a file, cannot be created or takes no file.
    """
    path = Path(folder)
    if path.exists() and not path.is_dir():
        raise OutputNotWritableError(f"{path} is a file; expected a folder to write into")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-check-"):
            pass
    except OSError as error:
        raise OutputNotWritableError(f"{path}: cannot write there ({error.strerror or error})") from None
    return path


def claim_output_file(path: str | os.PathLike[str], overwrite: bool = False, flag: str = "--overwrite") -> Path:
    """Check, before any work, that a program may write the file ``path``.

    :param path: the file to be written.
    :param overwrite: whether an existing file may be replaced.
    :param flag: the option that asks for replacing, named in the message.
    :returns: the path, its folder created and proven writable.
    :raises OutputExistsError: when the file exists and ``overwrite`` is False.
    :raises OutputNotWritableError: when it is a folder or its folder cannot be written.
    """
    target = Path(path)
    if target.is_dir():
        raise OutputNotWritableError(f"{target} is a folder; expected the path of a file to write")
    if target.exists() and not overwrite:
        raise OutputExistsError(
            f"{target} already exists; refusing to replace it: give another path, or {flag} to replace it"
        )
    check_writable_dir(target.parent if str(target.parent) else Path("."))
    return target


def claim_run_dir(
    folder: str | os.PathLike[str],
    finished: Iterable[str],
    overwrite: bool = False,
    what: str = "a finished run",
    flag: str = "--overwrite",
) -> Path:
    """Check, before any work, that a program may write its run into ``folder``.

    A folder without any of the ``finished`` files (absent, empty, or an interrupted run's leftovers, which the
    program resumes or rewrites) is taken; one holding a finished result only with ``overwrite``.

    :param folder: the run's folder.
    :param finished: the names of the files that a finished run leaves there (e.g. ``results.json``).
    :param overwrite: whether a finished run there may be replaced.
    :param what: what a finished run is, named in the message.
    :param flag: the option that asks for replacing, named in the message.
    :returns: the folder, created and proven writable.
    :raises OutputExistsError: when a finished run is there and ``overwrite`` is False.
    :raises OutputNotWritableError: when the folder cannot be created or written.
    """
    path = Path(folder)
    held = sorted(name for name in finished if (path / name).exists()) if path.is_dir() else []
    if held and not overwrite:
        raise OutputExistsError(
            f"{path} already holds {what} ({', '.join(held)}); refusing to replace it: give "
            f"another name or folder, or {flag} to replace it"
        )
    return check_writable_dir(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` so that a reader (or a crash, or a full disk) sees the old file or the new one,
    never a part: through a temporary file in the same folder, removed when the write fails.

    :param path: the file.
    :param text: its new content (UTF-8).
    :returns: the path.
    :raises OSError: when the write fails (the old file, if any, is kept).
    """
    from grasp_env.store.atomic import atomic_replace

    target = Path(path)
    if target.exists() and not target.is_file():  # a device or a pipe is written in place, never replaced
        with open(target, "w", encoding="utf-8") as stream:
            stream.write(text)
        return target
    atomic_replace(target, lambda tmp: tmp.write_text(text, encoding="utf-8"))
    return target
