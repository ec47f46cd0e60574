"""Output files and folders, all or nothing: every output is written in a hidden temporary folder
beside its target and moved into place with one rename. Output paths are checked before any work.

A temporary folder is named `.<target>.ffrf-<random>.tmp` and is locked (flock) by the process
writing it for as long as it lives. The kernel drops the lock when that process dies, however it
dies (kill -9 too), so a later run knows a temporary it can lock is abandoned, and removes it
(`remove_abandoned`, called before every write into the same folder). No age guess is needed.
"""
import contextlib
import ctypes
import errno
import fcntl
import os
import re
import shutil
import tempfile
from pathlib import Path

from .errors import InputError

_TEMP = re.compile(r"\.(?P<target>.+)\.ffrf-[A-Za-z0-9_]+\.tmp")

# The entries a results folder may hold (multibody/results.py writes them, manifest.json names the
# run that did). A folder holding anything else is not replaced: it is the user's.
RESULTS_ENTRIES = frozenset({"sensors.csv", "results.h5", "sensors.png", "deflection.png", "energy.png",
                             "constraints.png", "reactions.png", "animation.pvd", "animation", "manifest.json"})
# ... and a study folder (ffrf/study_runner.py): its tables, plot, runs and build cache.
STUDY_ENTRIES = frozenset({"study.csv", "study.md", "pareto.png", "runs", "build"})


def fault_point(name: str):
    """Die here (SIGKILL) when FFRF_KILL_AT names this point: lets the tests kill a run at each
    step of a commit and check that no output mixes two runs."""
    if os.environ.get("FFRF_KILL_AT") == name:
        os.kill(os.getpid(), 9)


@contextlib.contextmanager
def locked_temporary(target: Path):
    """A new temporary folder beside `target`, locked by this process until the block ends, then
    removed with whatever is still in it (by the next run, should this one be killed)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_abandoned(target.parent)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.ffrf-", suffix=".tmp", dir=target.parent))
    fd = os.open(tmp, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield tmp
    except OSError as e:                                 # a full disk, a quota: name what was being written
        raise _named(e, target) from e
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        os.close(fd)


def _named(e: OSError, target: Path) -> OSError:
    """`e` as one line naming `target` and the system's reason. HDF5 gives the errno only
    inside a message of several lines, matplotlib sometimes no path."""
    code = e.errno
    if code is None:
        m = re.search(r"errno = (\d+)", str(e))
        code = int(m[1]) if m else None
    reason = os.strerror(code) if code else (str(e).splitlines() or [type(e).__name__])[0]
    return OSError(code, reason, str(target))


def remove_abandoned(folder) -> list:
    """Remove the temporary folders in `folder` whose writer has died (their lock is free);
    returns their paths. A temporary of a live run, locked, is left alone."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    removed = []
    for path in (Path(folder) / n for n in names if _TEMP.fullmatch(n)):
        try:
            fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue                                     # a live run's
        shutil.rmtree(path, ignore_errors=True)
        os.close(fd)
        removed.append(path)
    return removed


@contextlib.contextmanager
def atomic_path(target):
    """Yield a temporary path for `target`'s content; on success rename it onto `target`.

    On any exception (or a kill) nothing is left at `target` but what was there before. A
    folder at `target` is refused (InputError) before anything is written."""
    target = Path(target)
    if target.is_dir():
        raise InputError("output file", str(target), "is an existing folder; allowed: a file path")
    with locked_temporary(target) as tmp:
        path = tmp / target.name
        path.touch()
        yield path
        fault_point("file:before-rename")
        os.replace(path, target)


@contextlib.contextmanager
def atomic_folder(target):
    """Yield a new empty folder; on success it replaces the folder `target` in one rename.

    Until that rename `target` keeps the previous content untouched, and after it holds only
    what this block wrote: it never mixes the two. An existing `target` must hold only
    RESULTS_ENTRIES (check_results_folder)."""
    target = Path(target).resolve()
    check_results_folder(target, "results folder")
    with locked_temporary(target) as tmp:
        new = tmp / "new"
        new.mkdir()
        yield new
        fault_point("results:before-swap")
        _swap_in(new, target, tmp / "old")
        fault_point("results:after-swap")


_RENAME_EXCHANGE = 2                      # linux/fs.h
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> int:
    """Exchange two paths atomically (Linux renameat2); 0, or the errno why not."""
    renameat2 = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)
    if renameat2 is None:
        return errno.ENOSYS
    ok = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0
    return 0 if ok else ctypes.get_errno()


def _swap_in(new: Path, target: Path, old: Path):
    """Put the folder `new` at `target`. An existing `target` is exchanged with it atomically
    (renameat2 RENAME_EXCHANGE; the previous results are then at `new`); where the file system
    cannot exchange, it is first moved to `old` (`target` is missing for an instant, never mixed)."""
    if not target.exists():
        os.rename(new, target)
        return
    err = _exchange(new, target)
    if err == 0:
        return
    if err not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        raise OSError(err, os.strerror(err), str(target))
    os.rename(target, old)
    fault_point("results:between-renames")
    os.rename(new, target)


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_dir(path, field: str):
    """Refuse, before any work, an output folder that is an existing file or cannot be made."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(field, str(path), "is an existing file; allowed: a folder (new or existing)")
    _check_writable(_nearest_existing(path), path, field)


def _check_writable(base: Path, path: Path, field: str):
    """Make and remove a folder in `base`: what permissions say is not all (a read-only mount,
    /proc, a full inode table)."""
    if not base.is_dir():
        raise InputError(field, str(path), f"cannot be written ({base} is not a folder)")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".ffrf-probe-", dir=base))
    except OSError as e:
        raise InputError(field, str(path), f"cannot be written: no folder can be made in {base} ({e.strerror}); "
                         "allowed: a folder on a writable file system") from None


def check_results_folder(path, field: str, entries=RESULTS_ENTRIES, what: str = "run"):
    """Refuse, before any work, a results folder that cannot be made, or an existing one that
    holds anything but what an earlier `what` wrote (`entries`: a run replaces the whole folder,
    a study its tables, runs and cache)."""
    check_output_dir(path, field)
    path = Path(path)
    if path.is_dir():
        other = sorted(set(os.listdir(path)) - entries)
        if other:
            raise InputError(field, str(path), f"holds {other[0]!r}{' and others' if len(other) > 1 else ''}, "
                             f"which is not ffrf's output of a {what}; allowed: a new folder, an empty one, or "
                             f"one an earlier {what} wrote")
        _check_writable(path.resolve().parent, path, field)


def check_output_file(path, field: str):
    """Refuse, before any work, an output file that is an existing folder or cannot be made."""
    path = Path(path)
    if path.is_dir():
        raise InputError(field, str(path), "is an existing folder; allowed: a file path")
    _check_writable(_nearest_existing(path.parent), path, field)


def free_bytes(path) -> int:
    """Bytes free to an unprivileged writer on the file system that holds `path` (or would:
    its nearest existing ancestor)."""
    st = os.statvfs(_nearest_existing(Path(path).resolve()))
    return st.f_bavail * st.f_frsize
