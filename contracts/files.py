"""Output files: atomic writes (a temporary file beside the target, then a rename), and output
paths checked before any work is done."""
import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(target):
    """Yield a temporary path in the target's folder; rename it onto `target` on success.

    On any exception the temporary file is removed, so no partial output is ever left. A
    folder at `target` is refused (InputError) before anything is written.
    """
    target = Path(target)
    if target.is_dir():
        from .errors import InputError
        raise InputError("output file", str(target), "is an existing folder; allowed: a file path")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)               # mkstemp's 0600 is not what users expect
    try:
        yield Path(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output_dir(path, field: str):
    """Refuse, before any work, an output folder that is an existing file or cannot be made."""
    from .errors import InputError
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(field, str(path), "is an existing file; allowed: a folder (new or existing)")
    base = _nearest_existing(path)
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise InputError(field, str(path), f"cannot be written ({base} is not a writable folder)")


def check_output_file(path, field: str):
    """Refuse, before any work, an output file that is an existing folder or cannot be made."""
    from .errors import InputError
    path = Path(path)
    if path.is_dir():
        raise InputError(field, str(path), "is an existing folder; allowed: a file path")
    base = _nearest_existing(path.parent)
    if not base.is_dir() or not os.access(base, os.W_OK | os.X_OK):
        raise InputError(field, str(path), f"cannot be written ({base} is not a writable folder)")
