"""Network files on disk: atomic saves with a backup, names that cannot leave their folder.

A save writes a temporary file beside the target, fsyncs it, keeps the
previous version as ``NAME.bak`` (a hard link to the old file, or a copy)
and renames the new file over the old one, then fsyncs the folder. A save
that fails half-way leaves the old file as it was and no temporary file
behind. Saves are serialised by a lock (in the process) and ``flock`` on a
lock file (between processes). The lock files live in a folder of the user's
own in the system's temporary folder, one per folder saved to (named by a
hash of its path), so nothing but networks and their backups is left in the
networks folder.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import tempfile
import threading
import uuid
from pathlib import Path, PurePosixPath

from .io import NetworkError, dump_network, load_network
from .schema import Network

BACKUP_SUFFIX = ".bak"
_MAX_NAME = 1024  # the whole relative name
_MAX_PART_BYTES = 200  # each folder or file name, in UTF-8 (file systems allow 255; room for ".bak")


class StoreError(ValueError):
    """A name that is not a network file under the folder (``path`` says which field)."""

    def __init__(self, message: str, path: str = "path"):
        super().__init__(message)
        self.path = path


def backup_of(path: Path) -> Path:
    return path.with_name(path.name + BACKUP_SUFFIX)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_process_lock = threading.Lock()


def lock_path(folder: Path) -> Path:
    """The lock file of saves into ``folder``: the same for every process of this user on this machine.

    Its folder (``finegrain-locks-UID`` in the temporary folder) is made private; one that another user
    made first is refused (``PermissionError``) rather than shared."""
    locks = Path(tempfile.gettempdir()) / f"finegrain-locks-{os.getuid()}"
    locks.mkdir(mode=0o700, exist_ok=True)
    st = locks.lstat()
    if st.st_uid != os.getuid() or not locks.is_dir() or locks.is_symlink():
        raise PermissionError(13, "the lock folder belongs to another user", str(locks))
    digest = hashlib.sha256(os.fsencode(folder.resolve())).hexdigest()[:32]
    return locks / f"{digest}.lock"


def atomic_write(path: Path, text: str, keep_backup: bool = True) -> None:
    """Replace ``path`` by ``text`` all at once; the previous version becomes ``path.bak``."""
    folder = path.parent
    tag = f"{os.getpid()}.{uuid.uuid4().hex[:8]}"
    tmp, bak_tmp = folder / f".fg-{tag}.tmp", folder / f".fg-{tag}.bak.tmp"  # short: any valid name fits
    with _process_lock, open(lock_path(folder), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            with open(tmp, "x", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            if keep_backup and path.exists():
                try:
                    os.link(path, bak_tmp)
                except OSError:  # no hard links here: copy
                    shutil.copyfile(path, bak_tmp)
                os.replace(bak_tmp, backup_of(path))
            os.replace(tmp, path)
            _fsync_dir(folder)
        finally:
            for leftover in (tmp, bak_tmp):
                leftover.unlink(missing_ok=True)
            fcntl.flock(lock, fcntl.LOCK_UN)


class NetworkStore:
    """The networks folder: where saves go, by a name relative to it."""

    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()

    def resolve(self, name: object) -> Path:
        """The file a name means, or ``StoreError``: absolute paths, ``..``, hidden or non-JSON names and
        links out of the folder are refused."""
        if not isinstance(name, str) or not name.strip():
            raise StoreError("expected a file name under the networks folder, e.g. \"mine.json\"")
        if len(name) > _MAX_NAME or "\x00" in name or "\\" in name:
            raise StoreError(f"{name[:60]!r} is not a file name this server accepts")
        pure = PurePosixPath(name)
        if pure.is_absolute() or name.startswith("~"):
            raise StoreError(f"{name!r}: absolute paths are refused; name a file under the networks folder")
        if any(part in ("..", ".") or part.startswith(".") for part in pure.parts):
            raise StoreError(f"{name!r}: '..', '.' and hidden names are refused")
        if any(len(part.encode("utf-8")) > _MAX_PART_BYTES for part in pure.parts):
            raise StoreError(f"{name[:60]!r}: a folder or file name longer than {_MAX_PART_BYTES} bytes")
        if pure.suffix != ".json":
            raise StoreError(f"{name!r}: a network file name ends in .json")
        path = (self.root / pure).resolve()
        if not path.is_relative_to(self.root):
            raise StoreError(f"{name!r} leads out of the networks folder")
        return path

    def save(self, name: object, network: Network) -> Path:
        path = self.resolve(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, dump_network(network))
        return path


def load_or_recover(path: str | Path) -> tuple[Network, list[str]]:
    """The network at ``path`` for a server that must start anyway: else its backup, else an empty
    network. Returns it with what went wrong, as lines for the user (empty when the file was fine)."""
    path = Path(path)
    try:
        return load_network(path), []
    except NetworkError as err:
        notes = [f"{path}: not loaded: " + "; ".join(err.lines()[:5])]
    backup = backup_of(path)
    if backup.exists():
        try:
            net = load_network(backup)
            return net, notes + [f"started on the backup {backup}"]
        except NetworkError as err:
            notes.append(f"{backup}: not loaded either: " + "; ".join(err.lines()[:3]))
    empty = Network.model_validate({"format": "finegrain.network", "version": 1, "units": [], "links": [],
                                    "name": "empty"})
    return empty, notes + ["started on an empty network (add units in the UI, or import one)"]


__all__ = ["NetworkStore", "StoreError", "atomic_write", "backup_of", "load_or_recover", "lock_path"]
