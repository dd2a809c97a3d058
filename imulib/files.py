"""Writing files safely: every output appears complete or not at all, and never over a file
that appeared meanwhile.

One implementation for the whole package (the ``imulib`` command, the stand-ins of ``make
data``, the figures): each output is written to a hidden temporary file next to its target
and moved into place only when complete. :class:`Outputs` does it for the several outputs of
one command at once, all or nothing:

* **No overwrite unless asked.** Without ``overwrite``, the move is ``os.link(tmp, target)``
  (which fails if ``target`` exists, atomically: a file created after any pre-flight check
  survives, and of two concurrent writers exactly one wins) and then ``unlink(tmp)``. On a
  file system without hard links the fallback is as safe: ``open(target, O_CREAT | O_EXCL)``
  claims the name (again failing if it exists) and ``os.replace`` puts the content over
  that claimed, empty file of our own. With ``overwrite``, ``os.replace``.
* **All or nothing.** Nothing is moved until every output has been written; if moving one
  fails, the ones already moved are removed again (they are this run's files), and every
  temporary file is deleted. An exception anywhere (``KeyboardInterrupt``, the
  :class:`Interrupted` that :func:`exit_on_signals` raises for SIGTERM) deletes the temporary
  files on the way out.
"""

from __future__ import annotations

import errno
import os
import secrets
import signal
import threading
from contextlib import contextmanager
from pathlib import Path

__all__ = ["Interrupted", "OutputExists", "Outputs", "atomic_path", "exit_on_signals",
           "write_atomic"]  # fmt: skip

# errno values of a file system that has no hard links (FAT, some network mounts).
_NO_LINKS = {errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK}


class OutputExists(FileExistsError):
    """The target of an output exists (it appeared after the pre-flight check, say)."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived (a ``BaseException``, like ``KeyboardInterrupt``, so that no
    ``except Exception`` swallows it). ``status`` is the conventional exit status 128 + N."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.status = 128 + signum


@contextmanager
def exit_on_signals():
    """Turn SIGINT and SIGTERM into :class:`Interrupted` inside the block.

    SIGTERM's default action kills the process at once, with no ``finally`` run, so a
    temporary file would stay behind; raised as an exception instead, every cleanup runs.
    The first signal also ignores any further one, so that cleanup is not cut short. The
    previous handlers are restored on exit; a signal ignored on entry stays ignored.
    """
    caught = (signal.SIGINT, signal.SIGTERM)
    if threading.current_thread() is not threading.main_thread():  # only it may set handlers
        yield
        return

    def handler(signum, frame):
        for s in caught:
            signal.signal(s, signal.SIG_IGN)
        raise Interrupted(signum)

    # A signal ignored on entry (SIGINT of a job started with & by a script) stays ignored.
    caught = [s for s in caught if signal.getsignal(s) is not signal.SIG_IGN]
    previous = {s: signal.signal(s, handler) for s in caught}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _plain_mode() -> int:
    """The permissions ``open(path, "w")`` would give (the temporary file is made 0600)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _exists(target: Path) -> OutputExists:
    return OutputExists(errno.EEXIST, "exists; use --force to overwrite it", str(target))


def _move_no_replace(tmp: Path, target: Path) -> None:
    """Move ``tmp`` to ``target``, failing with :class:`OutputExists` if ``target`` exists."""
    try:
        os.link(tmp, target)
    except FileExistsError:
        raise _exists(target) from None
    except OSError as e:
        if e.errno not in _NO_LINKS:
            raise
        try:  # no hard links here: claim the name exclusively, then replace our own claim
            os.close(os.open(target, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        except FileExistsError:
            raise _exists(target) from None
        try:
            os.replace(tmp, target)
        except BaseException:
            os.unlink(target)  # our own empty claim, not a file of anyone else's
            raise
        return
    os.unlink(tmp)


class Outputs:
    """The outputs of one run, written to temporary files and committed together.

    Use as a context manager: :meth:`path` gives the temporary path to write for a target;
    leaving the block normally commits every output (see the module docstring), leaving it
    by an exception discards them all.

    Parameters
    ----------
    overwrite : bool
        Replace existing targets (``--force``); otherwise an existing target raises
        :class:`OutputExists` at the commit and nothing of this run is left.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with Outputs() as out:
    ...     _ = out.path(d / "a.csv").write_text("t_s\\n")
    ...     _ = out.path(d / "b.csv").write_text("tau_s\\n")
    >>> sorted(p.name for p in d.iterdir())
    ['a.csv', 'b.csv']
    >>> with Outputs() as out:
    ...     _ = out.path(d / "c.csv").write_text("new\\n")
    ...     _ = out.path(d / "a.csv").write_text("new\\n")
    Traceback (most recent call last):
    ...
    imulib.files.OutputExists: [Errno 17] exists; use --force to overwrite it: '...a.csv'
    >>> sorted(p.name for p in d.iterdir()), (d / "a.csv").read_text()
    (['a.csv', 'b.csv'], 't_s\\n')
    """

    def __init__(self, *, overwrite: bool = False):
        self.overwrite = overwrite
        self._pending: list[tuple[Path, Path]] = []  # (temporary, target)

    def path(self, target) -> Path:
        """A new temporary file next to ``target`` (same directory: the move is a rename).

        The name is registered before the file is made, so that a signal arriving at any
        moment (its handler raises :class:`Interrupted`) finds it in the list that
        :meth:`discard` deletes: with ``tempfile.mkstemp`` a signal between the file's
        creation and its registration left a ``.tmp`` behind.
        """
        target = Path(target)
        while True:
            tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
            self._pending.append((tmp, target))
            try:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                break
            except FileExistsError:  # another file of that name: not ours, try another
                self._pending.remove((tmp, target))
            except BaseException:  # not made (no space, no permission) or interrupted
                if not tmp.exists():
                    self._pending.remove((tmp, target))
                raise
        os.chmod(tmp, _plain_mode())
        return tmp

    def commit(self) -> None:
        """Move every temporary file to its target; on any failure, undo and re-raise."""
        done = []
        try:
            for tmp, target in self._pending:
                if self.overwrite:
                    os.replace(tmp, target)
                else:
                    _move_no_replace(tmp, target)
                done.append(target)
        except BaseException:
            if not self.overwrite:  # the ones moved are this run's own files: take them back
                for target in done:
                    target.unlink(missing_ok=True)
            self.discard()
            raise
        self._pending.clear()

    def discard(self) -> None:
        """Delete every temporary file not yet committed."""
        for tmp, _ in self._pending:
            tmp.unlink(missing_ok=True)
        self._pending.clear()

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, kind, value, tb) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


@contextmanager
def atomic_path(target, *, overwrite: bool = False):
    """One output: yield a temporary path to write; it becomes ``target`` on success."""
    with Outputs(overwrite=overwrite) as out:
        yield out.path(target)


def write_atomic(target, data: bytes, *, overwrite: bool = True) -> None:
    """Write ``data`` to ``target`` atomically (replacing it by default: regenerated files)."""
    with atomic_path(target, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
