"""Output folders: the one rule every ``testbed`` command follows before it writes.

A command writes its results into a folder only when that folder is

- absent or empty, or
- an earlier output of the same command, recognised by the marker file :data:`MARKER` that the
  command leaves in every folder it writes.

Anything else is refused with :class:`OutputFolderError` (exit code 2 on the command line)
before any work starts: a file, a folder holding files the testbed did not write, the output of
another command, a folder that holds one of the command's inputs, a folder that cannot be
written. ``force`` never overrides these.

An earlier output is replaced only once the new one is complete: the new folder is assembled
beside it (``.NAME.XXXXXXXX.part``) and renamed into place, so an error or a kill leaves the
earlier output as it was. Where an output records what made it (``identity``: a run's resolved
configuration, a sweep's file), an earlier output made with another identity is refused unless
``force`` is given; without an identity (``fire``, ``pursue``, ``count``, ...) an earlier
output of the same command is replaced.

While a command writes a folder it holds an exclusive lock on ``.NAME.lock`` beside it; the
operating system releases it when the process ends, even by ``kill -9``, so a second writer gets
a clear "in use" error and never a lost result, and the temporary folders of a killed writer are
removed by the next one.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import re
import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from algorithms.errors import TestbedError
from recordings.atomic import atomic_dir, write_text_atomic

__all__ = ["MARKER", "OutputClaim", "OutputFolderError", "check_output_file", "claim_output",
           "output_folder", "read_marker", "write_marker"]

#: The file every command writes into its output folder: ``{"command": ..., "identity": ...}``.
MARKER = ".testbed-output.json"


class OutputFolderError(TestbedError):
    """An output folder the command may not write (or not now)."""


@dataclass(frozen=True)
class OutputClaim:
    """A folder a command may write, held under its lock.

    Attributes
    ----------
    path : Path
        The output folder.
    command : str
        The command that claimed it (``run``, ``sweep``, ``fire``, ...).
    earlier : dict or None
        The marker of the earlier output in the folder, None when the folder is absent or empty.
    replace : bool
        Whether that earlier output is to be replaced (``force`` with another identity), rather
        than resumed or rewritten.
    """

    path: Path
    command: str
    earlier: dict[str, Any] | None
    replace: bool


def read_marker(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The marker of a testbed output folder, None where it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("command"), str) else None


def _canonical(identity: Any) -> str:
    return json.dumps(identity, sort_keys=True, default=str)


def _is_within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _check_target(target: Path, command: str, option: str, identity: Any, force: bool,
                  inputs: Iterable[str | os.PathLike[str] | None]
                  ) -> tuple[dict[str, Any] | None, bool]:
    """The earlier output's marker and whether to replace it; raise where writing is refused."""
    resolved = target.resolve()
    for item in inputs:
        if item is None:
            continue
        p = Path(item)
        if p.exists() and _is_within(p.resolve(), resolved):
            raise OutputFolderError(f"{option} {target}: holds the input {item}; choose an output "
                                    "folder outside the inputs")
    if target.is_symlink() and not target.exists():
        raise OutputFolderError(f"{option} {target}: is a broken symbolic link")
    if target.exists() and not target.is_dir():
        raise OutputFolderError(f"{option} {target}: is a file; expected a folder (absent, empty, "
                                f"or an earlier output of testbed {command})")
    if not target.exists():
        return None, False
    try:
        entries = list(target.iterdir())
    except OSError as exc:
        raise OutputFolderError(f"{option} {target}: cannot be read ({exc.strerror})") from None
    if not entries:
        return None, False
    marker = read_marker(target)
    if marker is None:
        raise OutputFolderError(
            f"{option} {target}: holds files that testbed {command} did not write (no {MARKER}); "
            "choose a new or empty folder (nothing was changed)")
    if marker["command"] != command:
        raise OutputFolderError(
            f"{option} {target}: holds the output of testbed {marker['command']}, not of testbed "
            f"{command}; choose another folder (nothing was changed)")
    if identity is None or _canonical(marker.get("identity")) == _canonical(identity):
        return marker, False
    if not force:
        raise OutputFolderError(
            f"{option} {target}: holds an earlier output of testbed {command} made with another "
            "configuration; choose another folder, or pass --force to replace it (nothing was "
            "changed)")
    return marker, True


_PARTIAL = r"\.{name}\.([a-z0-9_]{{8}}\.part|old-\d+)"


def _remove_stale(target: Path) -> None:
    """Remove what a killed writer of ``target`` left beside it (the caller holds the lock)."""
    pattern = re.compile(_PARTIAL.format(name=re.escape(target.name)))
    with contextlib.suppress(OSError):
        for p in target.parent.iterdir():
            if pattern.fullmatch(p.name):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def _lock(path: Path, option: str, target: Path) -> int:
    """Take the exclusive lock ``path`` (created if need be); raise if another process holds it."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise OutputFolderError(f"{option} {target}: cannot be written in {path.parent} "
                                    f"({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                who = f" (process {holder})" if holder.isdigit() else ""
                raise OutputFolderError(f"{option} {target}: in use by another testbed command"
                                        f"{who}; wait for it to finish or choose another "
                                        "folder") from None
            raise
        # the file may have been removed by the holder that just released it: lock the new one
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
            return fd
        os.close(fd)


def _writable_parent(target: Path, option: str) -> Path:
    """``target``'s parent folder, created if need be; raise unless it can be written."""
    parent = target.parent
    if parent.exists() and not parent.is_dir():
        raise OutputFolderError(f"{option} {target}: {parent} is a file, not a folder")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(f"{option} {target}: cannot create {parent} "
                                f"({exc.strerror})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{option} {target}: {parent} is not writable")
    return parent


@contextlib.contextmanager
def claim_output(path: str | os.PathLike[str], command: str, *, identity: Any = None,
                 force: bool = False, inputs: Iterable[str | os.PathLike[str] | None] = (),
                 option: str = "--out") -> Iterator[OutputClaim]:
    """Check that ``command`` may write ``path`` and hold its lock for the block.

    Parameters
    ----------
    path : path
        The output folder.
    command : str
        The command's name, recorded in the marker.
    identity : JSON-like, optional
        What the output is made from (a run's resolved configuration); an earlier output with
        another identity is refused unless ``force``.
    force : bool
        Replace an earlier output of the same command made with another identity.
    inputs : iterable of path or None
        The command's input files and folders (None entries are ignored); an output folder
        holding one is refused.
    option : str
        The option that named the folder, for the messages.

    Raises
    ------
    OutputFolderError
        Where the rule above forbids writing ``path``, or another command is writing it.
    """
    target = Path(path)
    parent = _writable_parent(target, option)
    lock = parent / f".{target.name}.lock"
    fd = _lock(lock, option, target)
    try:
        earlier, replace = _check_target(target, command, option, identity, force, inputs)
        _remove_stale(target)
        yield OutputClaim(target, command, earlier, replace)
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)


def write_marker(folder: Path, command: str, identity: Any = None) -> None:
    """Write the marker of ``command``'s output into ``folder``."""
    write_text_atomic(folder / MARKER, json.dumps({"command": command, "identity": identity},
                                                  indent=1, sort_keys=True, default=str) + "\n")


@contextlib.contextmanager
def output_folder(path: str | os.PathLike[str], command: str, *, identity: Any = None,
                  force: bool = False, inputs: Iterable[str | os.PathLike[str] | None] = (),
                  option: str = "--out") -> Iterator[Path]:
    """Claim ``path`` (:func:`claim_output`) and yield a temporary folder that replaces it.

    The temporary folder is created beside ``path`` at once (so an unwritable place fails before
    any work) and renamed onto ``path`` with the marker when the block succeeds; on an error it is
    removed and ``path`` is left as it was.
    """
    with claim_output(path, command, identity=identity, force=force, inputs=inputs,
                      option=option) as claim, atomic_dir(claim.path) as tmp:
        yield tmp
        write_marker(tmp, command, identity)


def check_output_file(path: str | os.PathLike[str], command: str, *,
                      is_own: Callable[[Path], bool], force: bool = False,
                      inputs: Iterable[str | os.PathLike[str] | None] = (),
                      option: str = "--out") -> Path:
    """The output-folder rule for a command that writes one file (a model), checked up front.

    ``path`` may be absent, or a file that ``command`` wrote earlier (``is_own`` recognises it;
    it is replaced only with ``force``, since it holds finished work). A folder, a file the
    command did not write, an input, a parent that cannot be written: refused with
    :class:`OutputFolderError` before any work. The file itself is then written atomically by
    the command (temporary file beside it, renamed), so a kill leaves the earlier one intact.
    """
    target = Path(path)
    for item in inputs:
        if item is None or not Path(item).exists():
            continue
        if target.resolve() == Path(item).resolve():
            raise OutputFolderError(f"{option} {target}: is one of the inputs; choose another "
                                    "file")
        if _is_within(target.resolve(), Path(item).resolve()):
            raise OutputFolderError(f"{option} {target}: lies in the input folder {item}; "
                                    "choose a file outside the inputs")
    if target.is_dir():
        raise OutputFolderError(f"{option} {target}: is a folder; expected a file name")
    if target.exists():
        if not is_own(target):
            raise OutputFolderError(f"{option} {target}: exists and was not written by testbed "
                                    f"{command}; choose another file name (nothing was changed)")
        if not force:
            raise OutputFolderError(f"{option} {target}: holds an earlier output of testbed "
                                    f"{command}; pass --force to replace it (nothing was "
                                    "changed)")
        if not os.access(target, os.W_OK):
            raise OutputFolderError(f"{option} {target}: is not writable")
    _writable_parent(target, option)
    return target
