"""The report folder: always either the previous report or the new one, whatever happens.

- :func:`report_folder` is entered before any computing: it checks that ``--out`` can hold a
  report (not a file, not a folder of other content, in a writable place) and takes an
  exclusive lock on it (``fcntl.flock`` of the hidden file ``.OUT.lock`` beside it), so a
  second run into the same folder is refused at once with one line instead of interleaving.
  The kernel drops the lock when its holder dies, so a killed run never leaves it taken.
- Under the lock, temporary folders of earlier runs that were killed (``.OUT.new-*``,
  ``.OUT.old-*`` beside it) are removed; if such a run was killed between the two renames of
  the fallback swap (below), the previous report is first moved back into place.
- :meth:`ReportFolder.publish` writes the new report into a temporary folder beside ``OUT``
  and swaps the two with one ``renameat2(RENAME_EXCHANGE)`` (Linux 3.15+, local
  filesystems): at no instant is ``OUT`` missing or partly written. Where the platform or
  filesystem cannot exchange, it renames the old report aside and the new one into place
  (a kill between the two is repaired by the next run, see above).
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from flexmodes.errors import CaseError

#: A file every report folder holds, so that only a report folder is ever replaced.
MARKER = ".flexmodes-report"

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


class _Names(NamedTuple):
    """The names next to a report folder ``out``."""

    new_prefix: str  #: of the temporary folder the new report is written into
    old_prefix: str  #: of the temporary folder the replaced report is moved to
    lock: str  #: of the lock file


def _names(out: Path) -> _Names:
    return _Names(f".{out.name}.new-", f".{out.name}.old-", f".{out.name}.lock")


def _refuse(out: Path, found: str) -> CaseError:
    return CaseError(
        "<command line>",
        "--out",
        f"{out} ({found})",
        "a new or empty folder, or one that holds an earlier flexmodes report (it is "
        "replaced), in a place this user may write to",
    )


def check_target(out: Path) -> None:
    """Refuse a report folder that is a file, or a folder holding something else."""
    if out.exists() and not out.is_dir():
        raise CaseError("<command line>", "--out", f"{out} (a file)", "a folder for the report")
    try:
        foreign = out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists()
    except OSError as exc:
        raise _refuse(out, f"cannot be read: {exc.strerror}") from None
    if foreign:
        raise _refuse(out, "a folder with other content")


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` atomically; False if the platform or filesystem cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    renameat2.argtypes += [ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _remove_stale(out: Path) -> None:
    """Under the lock: repair a swap cut short, then remove earlier runs' temporary folders."""
    new_prefix, old_prefix, _ = _names(out)
    parent = out.parent
    stale = sorted(p for p in parent.iterdir() if p.name.startswith((new_prefix, old_prefix)))
    if not out.exists():
        # killed between "old report aside" and "new report in place": bring the old one back
        for p in stale:
            if p.name.startswith(old_prefix) and (p / MARKER).is_file():
                os.rename(p, out)
                stale.remove(p)
                break
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)


@dataclass
class ReportFolder:
    """A report folder taken for one run (see :func:`report_folder`).

    Attributes
    ----------
    out : Path
        The report folder (absolute).
    """

    out: Path

    def publish(self, fill: Callable[[Path], None]) -> Path:
        """Write the new report with ``fill(folder)`` and put it in place of the old one.

        ``fill`` writes every file into the (empty, temporary) folder it is given; only when
        it has returned does the folder replace ``out``. If it raises (a full disk, Ctrl-C),
        the temporary folder is removed and ``out`` is untouched.

        Returns
        -------
        Path
            ``out``.
        """
        out = self.out
        new_prefix, old_prefix, _ = _names(out)
        tmp = Path(tempfile.mkdtemp(prefix=new_prefix, dir=out.parent))
        try:
            os.chmod(tmp, 0o755)
            fill(tmp)
            (tmp / MARKER).write_text("written by flexmodes report; replaced by the next run\n")
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        if not out.exists():
            os.rename(tmp, out)
        elif _exchange(tmp, out):
            # tmp now holds the old report
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            old = Path(tempfile.mkdtemp(prefix=old_prefix, dir=out.parent))
            old.rmdir()
            os.rename(out, old)
            os.rename(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        return out


@contextmanager
def report_folder(out: str | Path) -> Iterator[ReportFolder]:
    """Take ``out`` for one report run: checked, writable, locked, cleaned of stale runs.

    Enter it before computing anything, so that a folder that cannot take the report is
    refused at once.

    Raises
    ------
    flexmodes.errors.CaseError
        If ``out`` is a file, a folder of other content, not in a writable place (under a
        file, read-only, ``/proc``), or another run is writing into it.
    """
    out = Path(os.path.abspath(out))
    check_target(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _refuse(out, f"its folder cannot be made: {exc.strerror}") from None
    lock_name = _names(out).lock
    try:
        fd = os.open(out.parent / lock_name, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise _refuse(out, f"not writable: {exc.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CaseError(
                "<command line>",
                "--out",
                f"{out} (another flexmodes report is being written into it right now)",
                "a folder no other run is writing to: wait for that run to end, or choose "
                "another --out",
            ) from None
        try:
            probe = tempfile.mkdtemp(prefix=_names(out).new_prefix, dir=out.parent)
            os.rmdir(probe)
            _remove_stale(out)
        except OSError as exc:
            raise _refuse(out, f"not writable: {exc.strerror}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield ReportFolder(out)
    finally:
        os.close(fd)  # releases the lock
