"""Everything a run writes goes through here.

- :func:`check_out_dir` / :func:`check_out_file`: refuse an output path that cannot be written
  (empty, a file where a folder is wanted, a path under a file, an unwritable place) *before* any
  work, with one :class:`~suspension.exceptions.ParameterError`.
- :func:`claim_output`: a run holds its output folder (or file) from before any work to the end: a
  lock refuses a second run into it, and its outputs are committed as one set from a temporary
  folder inside it (:meth:`OutputClaim.writing`; :func:`atomic_dir` for short), so a failed or
  interrupted run leaves nothing half-written, the folder's files all come from one run (the
  previous run's other outputs are removed, and the claim says what it replaced), and every OS
  error is one :class:`~suspension.exceptions.OutputError` naming the file.
  :func:`atomic_write_text` writes one file through a temporary beside it. Files get the user's
  normal permissions (``0666 & ~umask``), not the 0600 of a temporary file.
- :func:`to_json` / :func:`write_json`: strict JSON; a NaN or infinity is an error, never a number.
- :func:`write_table` / :func:`table_text`: the one CSV writer (columns or rows; floats as their
  shortest exact repr, a missing or non-finite value as an empty cell).
- :func:`provenance`: how a result was made (version, configuration, controller and design hash,
  road, step, duration, engine), one function for every command.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import math
import os
import shlex
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from suspension.exceptions import OutputError, ParameterError, SimulationError

__all__ = ["atomic_dir", "atomic_write_text", "write_json", "to_json", "check_out_dir", "check_out_file",
           "write_table", "table_text", "provenance", "version", "file_sha256", "file_mode", "dir_mode",
           "claim_output", "OutputClaim", "read_manifest", "LOCK_NAME", "MANIFEST_NAME", "SWEEP_FILES", "TMP_PREFIX",
           "design_record"]

_NAME_MAX = 255  # longest file name on the usual file systems (ext4, xfs, btrfs, tmpfs, APFS)


def version() -> str:
    """The installed package's version (from its metadata: one source of truth, pyproject.toml).

    Returns
    -------
    str
        ``0+unknown`` when run from a source tree that was never installed.

    Examples
    --------
    >>> isinstance(version(), str)
    True
    """
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _v

    try:
        return _v("suspension")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "0+unknown"


def _umask() -> int:
    # Linux reports the umask without changing it; elsewhere set and restore it at once.
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def file_mode() -> int:
    """The mode a normally created file gets: ``0o666 & ~umask``.

    Returns
    -------
    int

    Examples
    --------
    >>> file_mode() & ~0o666
    0
    """
    return 0o666 & ~_umask()


def dir_mode() -> int:
    """The mode a normally created folder gets: ``0o777 & ~umask``.

    Returns
    -------
    int

    Examples
    --------
    >>> dir_mode() & ~0o777
    0
    """
    return 0o777 & ~_umask()


# ------------------------------------------------------------------------------------ checks
def _nearest_existing(p: Path) -> Path:
    anc = p
    while True:
        try:
            if anc.exists() or anc.is_symlink():
                return anc
        except OSError:  # e.g. no permission to look inside a parent
            return anc
        if anc.parent == anc:
            return anc
        anc = anc.parent


def _check_writable_place(option: str, shown: str, target: Path) -> None:
    """``target`` does not exist or is a folder; refuse unless it can be created / written in."""
    target = Path(os.path.abspath(target))
    anc = _nearest_existing(target)
    if not anc.is_dir():
        raise ParameterError(f"{option} = {shown!r}: {str(anc)!r} is not a folder; the output cannot go"
                             " under it")
    for part in target.relative_to(anc).parts:
        if len(os.fsencode(part)) > _NAME_MAX:
            raise ParameterError(f"{option} = {shown!r}: the name {part[:20]!r}... is longer than"
                                 f" {_NAME_MAX} bytes")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} = {shown!r}: {str(anc)!r} is not writable")
    # os.access says yes to root everywhere and knows nothing of some file systems: try it.
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".suspension-write-test-", dir=anc))
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ParameterError(f"{option} = {shown!r}: cannot write in {str(anc)!r} ({why})") from None


def check_out_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Refuse an output folder that cannot be written, before any work is done.

    Parameters
    ----------
    path : the folder a command will create (or write into, if it exists).
    option : the option's name, for the message.

    Returns
    -------
    Path
        ``path`` as a Path. Nothing is created.

    Raises
    ------
    ParameterError
        ``''``; an existing file; a path under a file (``/dev/null/x``); a name too long; a place
        that is not writable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> check_out_dir(pathlib.Path(tempfile.mkdtemp()) / "run").name
    'run'
    >>> check_out_dir("/dev/null/run")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --out = '/dev/null/run': '/dev/null' is not a folder; ...
    """
    shown = os.fspath(path)
    if not str(shown).strip():
        raise ParameterError(f"{option} = {shown!r}: an empty path; give a folder to write to")
    p = Path(shown)
    try:
        exists, is_dir = p.exists(), p.is_dir()
    except OSError as exc:
        raise ParameterError(f"{option} = {shown!r}: cannot be used ({exc.strerror})") from None
    if exists and not is_dir:
        raise ParameterError(f"{option} = {shown!r}: exists and is not a folder")
    _check_writable_place(option, shown, p)
    return p


def check_out_file(path: str | os.PathLike, option: str = "--out", replaces: Callable[[Path], bool] | None = None,
                   replaces_what: str = "") -> Path:
    """Refuse an output file that cannot be written, before any work is done.

    Parameters
    ----------
    path : str or PathLike
        The file a command will write.
    option : str
        The option's name, for the message.
    replaces : callable, optional
        ``replaces(path)`` is true for an existing file this output may overwrite (e.g.
        :func:`suspension.design.files.is_design_file`); any other existing file is refused rather
        than replaced.
    replaces_what : str
        What such a file is, for the message (``"design"``).

    Returns
    -------
    Path
        ``path`` as a Path. Nothing is created.

    Raises
    ------
    ParameterError
        ``''``, an existing folder or a name ending in a separator, an existing path that is not a
        regular file (a device such as ``/dev/null``, a pipe, a socket: a rename would replace it),
        an existing file of another kind than ``replaces``, a path under a file, a name too long, a
        parent folder that cannot be created or written in.

    Examples
    --------
    >>> import tempfile
    >>> check_out_file(tempfile.mkdtemp(), option="--save")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: --save = '...': is a folder; give a file name, e.g. design.json
    """
    shown = os.fspath(path)
    if not str(shown).strip():
        raise ParameterError(f"{option} = {shown!r}: an empty path; give a file to write, e.g. design.json")
    p = Path(shown)
    if str(shown).endswith(("/", os.sep)) or p.is_dir():
        raise ParameterError(f"{option} = {shown!r}: is a folder; give a file name, e.g. design.json")
    if len(os.fsencode(p.name)) > _NAME_MAX:
        raise ParameterError(f"{option} = {shown!r}: the file name is longer than {_NAME_MAX} bytes")
    _check_not_special(option, shown, p)
    if replaces is not None and p.is_file() and not replaces(p):
        raise ParameterError(f"{option} = {shown!r}: exists and is not a {replaces_what or 'file of this kind'}"
                             " file; it is not replaced: remove it or give another name")
    _check_writable_place(option, shown, Path(os.path.abspath(p)).parent)
    return p


def _check_not_special(option: str, shown: str, p: Path) -> None:
    """An existing path that is not a regular file (a device, a pipe, a socket) is never replaced:
    writing goes through a rename, which would put a regular file in its place."""
    if os.path.lexists(p) and not p.is_dir() and not p.is_file():
        raise ParameterError(f"{option} = {shown!r}: exists and is not a regular file (a device, a pipe or"
                             " a socket); give a file to write")


# ------------------------------------------------------------------------------------ writing
#: The lock file a run holds in its output folder while it works (``fcntl.flock``, advisory).
LOCK_NAME = ".suspension.lock"
#: The record of which run wrote a folder's outputs and which files they are.
MANIFEST_NAME = ".suspension-run.json"
#: A run's temporaries (folders and files) start so, inside the folder they go to.
TMP_PREFIX = ".suspension-tmp-"
_OLD_PREFIX = ".suspension-old-"  # the previous outputs, moved aside while a new set is committed
#: What marks a sweep's folder: a folder holding them is written only by that study's sweep.
SWEEP_FILES = ("study.json", "chunks")
_MANIFEST_FORMAT = "suspension-outputs/1"
_NO_LOCKS = {errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL, errno.ENOSYS}


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _holder_text(command: str | None) -> str:
    return f"pid {os.getpid()}: {command or shlex.join(sys.argv)}"


def _lock(lock_path: Path, refuse: Callable[[str], Exception], command: str | None) -> int | None:
    """An exclusive ``flock`` on ``lock_path`` (created), or ``None`` where the file system has no
    locks. A lock held by another process is refused at once, naming it."""
    try:
        import fcntl
    except ImportError:  # no POSIX locks (Windows): the folder is not guarded
        return None
    for _ in range(20):
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), file_mode())
        except OSError as exc:
            raise refuse(f"cannot create its lock file {str(lock_path)!r} ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise refuse(f"in use by another run ({' '.join(holder.split())}); wait for it to end or use"
                         " another folder") from None
        except OSError as exc:
            if exc.errno in _NO_LOCKS:  # e.g. some network file systems: go on unguarded
                return fd
            os.close(fd)
            raise refuse(f"cannot lock {str(lock_path)!r} ({exc.strerror})") from None
        try:  # the file a releasing run unlinked is not the lock any more: take the new one
            if _same_file(os.stat(lock_path), os.fstat(fd)):
                text = _holder_text(command).encode("utf-8", "replace")
                try:
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, text + b"\n", 0)
                except OSError:  # a full disk: the lock holds, only its note is missing
                    pass
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
    raise refuse(f"cannot take its lock {str(lock_path)!r} (it keeps changing)")


def _unlock(fd: int | None, lock_path: Path) -> None:
    if fd is None:
        return
    try:
        if _same_file(os.stat(lock_path), os.fstat(fd)):
            os.unlink(lock_path)  # before the close: a run that opened it meanwhile retries on a new file
    except OSError:
        pass
    os.close(fd)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        try:
            p.unlink()
        except FileNotFoundError:
            pass


def _in_the_way(dest: Path, new_is_dir: bool) -> str | None:
    """Why ``dest`` cannot be replaced by a new output (``None``: it can)."""
    if not os.path.lexists(dest):
        return None
    if dest.is_symlink():
        return None  # the link itself is replaced
    if dest.is_dir() and not new_is_dir:
        return "a folder is in its place"
    if not dest.is_dir() and not dest.is_file():
        return "a device, a pipe or a socket is in its place"
    return None


def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The record of the run that wrote ``folder``'s outputs (``command``, ``files``), or ``None``.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    dict or None
        ``None`` when the folder has no record or an unreadable one.

    Examples
    --------
    >>> import tempfile
    >>> read_manifest(tempfile.mkdtemp()) is None
    True
    """
    from suspension.inputs import read_input

    p = Path(folder) / MANIFEST_NAME
    if not os.path.lexists(p):
        return None
    try:
        data = json.loads(read_input(p, "run record", 1 << 20).decode("utf-8"))
    except (ParameterError, ValueError):
        return None
    if not (isinstance(data, dict) and isinstance(data.get("files"), list)
            and all(isinstance(f, str) and f and "/" not in f and f not in (".", "..") for f in data["files"])):
        return None
    return data


class OutputClaim:
    """A run's hold on its output folder (or file) from before any work to the end.

    Made by :func:`claim_output`. While it is held, another run into the same place is refused
    (an advisory ``flock`` on :data:`LOCK_NAME`); outputs are written into a temporary folder
    inside the output folder (:meth:`writing`), so on the same file system whatever the folder is
    (a mount point, a symlink to another disk), and committed as one set: the previous run's
    outputs this run does not write are removed (its record, :data:`MANIFEST_NAME`, says which
    they are) and :attr:`replaced` / :attr:`removed` say what changed.

    Attributes
    ----------
    path : Path
        The output folder or file, as given.
    kind : str
        ``"dir"`` or ``"file"``.
    replaced, removed : list of str
        Names replaced by this run's outputs and the previous run's outputs it removed.
    previous : str or None
        The command of the run whose outputs were replaced or removed.
    """

    def __init__(self, path: Path, kind: str, option: str, command: str | None) -> None:
        self.path, self.kind, self.option, self.command = path, kind, option, command
        self.folder = path if kind == "dir" else (path.parent if str(path.parent) else Path("."))
        self.lock_path = self.folder / (LOCK_NAME if kind == "dir" else f".{path.name}.suspension.lock")
        self.fd: int | None = None
        self.created: list[Path] = []  # folders made by this claim, outermost first
        self.committed = False
        self.replaced: list[str] = []
        self.removed: list[str] = []
        self.previous: str | None = None
        self.reserve: Path | None = None
        self.stopped: int | None = None  # a signal the application received: nothing is committed then

    # ---------------------------------------------------------------- messages
    def note(self) -> str | None:
        """What this run replaced in its folder, for one info line.

        Returns
        -------
        str or None
            ``None``: nothing was replaced.
        """
        if not (self.replaced or self.removed):
            return None
        if self.kind == "file":
            return f"replaced the earlier {self.path}"
        parts = []
        if self.replaced:
            parts.append(f"replaced {', '.join(self.replaced)}")
        if self.removed:
            parts.append(f"removed {', '.join(self.removed)}")
        who = f" of the earlier run ({self.previous})" if self.previous else ""
        return f"{str(self.folder).rstrip('/')}: {' and '.join(parts)}{who}"

    def _error(self, what: str, exc: OSError | None = None, tail: str = "nothing was written") -> OutputError:
        why = f": {exc.strerror or type(exc).__name__}" if exc is not None else ""
        return OutputError(f"cannot write {what}{why}; {tail}")

    # ---------------------------------------------------------------- a folder's output set
    @contextmanager
    def writing(self, keep: Sequence[str] = (), tail: str = "nothing was written") -> Iterator[Path]:
        """Yield a temporary folder inside the output folder; on success commit what it holds.

        The set is committed whole or not at all: an error anywhere (an OS error writing a file,
        a file of the set whose place is taken by a folder) leaves the output folder as it was,
        and every OS error becomes one :class:`~suspension.exceptions.OutputError` naming the file.

        Parameters
        ----------
        keep : sequence of str
            Outputs of this run already in the folder that are not in the set (a sweep's
            ``study.json`` and ``chunks``): kept, and recorded as this run's.
        tail : str
            What an error message says was kept.

        Yields
        ------
        Path

        Raises
        ------
        OutputError
            An OS error writing or committing the set, or a file of the set whose place is taken.
        """
        if self.kind != "dir":
            raise TypeError("writing() is for a folder claim")
        try:
            tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=self.folder))
        except OSError as exc:
            raise self._error(f"in {str(self.folder)!r}", exc, tail) from None
        try:
            try:
                yield tmp
                self.commit(tmp, keep, tail)
            except OSError as exc:
                raise self._error(repr(self._shown(exc, tmp)), exc, tail) from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def _shown(self, exc: OSError, tmp: Path) -> str:
        """The output an OS error was about: its file in the output folder, not in the temporary one."""
        name = exc.filename
        if name is None:  # a write() or close() error names no file: the one being written is the newest
            files = [p for p in tmp.rglob("*") if p.is_file()]
            name = max(files, key=lambda p: p.stat().st_mtime_ns) if files else None
        if name is None:
            return str(self.folder)
        name, t = str(name), str(tmp)
        if not name.startswith(t + os.sep):
            return name
        rel = Path(name[len(t) + 1:])
        return str(self.folder / rel.parent / _output_name(rel.name))

    def commit(self, tmp: Path, keep: Sequence[str] = (), tail: str = "nothing was written") -> None:
        """Move every file of ``tmp`` into the folder as one set (see :meth:`writing`).

        Parameters
        ----------
        tmp : Path
            The temporary folder holding the set.
        keep, tail
            As for :meth:`writing`.

        Raises
        ------
        OutputError
            A file of the set whose place is taken by a folder or a device (nothing is moved).
        OSError
            A rename that failed (the folder is put back as it was).
        KeyboardInterrupt
            The application was signalled to stop (:attr:`stopped`): nothing is committed.
        """
        self._check_stopped()
        out = self.folder
        items = sorted(tmp.iterdir(), key=lambda p: p.name)
        names = [p.name for p in items]
        for p in items:
            why = _in_the_way(out / p.name, p.is_dir())
            if why:
                raise self._error(repr(str(out / p.name)), tail=f"{why}; {tail} (remove it or use another"
                                  f" {self.option})")
        manifest = read_manifest(out)
        previous = set(manifest["files"]) if manifest else set()
        stale = sorted(n for n in previous - set(names) - set(keep) if os.path.lexists(out / n))
        existing = [n for n in names if os.path.lexists(out / n)]
        old = Path(tempfile.mkdtemp(prefix=_OLD_PREFIX, dir=out))
        moved: list[str] = []
        placed: list[str] = []
        lost: list[str] = []
        try:
            for n in existing + stale:
                os.rename(out / n, old / n)
                moved.append(n)
            mode = file_mode()
            for p in items:
                if p.is_file():
                    os.chmod(p, mode)  # whatever wrote it (a temp file, a library): the user's mode
                os.rename(p, out / p.name)
                placed.append(p.name)
            self._write_manifest(sorted({*names, *keep}))
        except BaseException as exc:
            for n in placed:
                _remove(out / n)
            for n in moved:  # the folder as it was
                try:
                    os.rename(old / n, out / n)
                except OSError:
                    lost.append(n)
            if lost and isinstance(exc, OSError):  # said, and kept where they are, never deleted
                raise self._error(repr(self._shown(exc, tmp)), exc, f"{tail}; the earlier {', '.join(lost)} could"
                                  f" not be put back and are kept in {str(old)!r}") from None
            raise
        finally:
            if not lost:
                shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        self.replaced = sorted(set(self.replaced) | set(existing))
        self.removed = sorted(set(self.removed) | set(stale))
        if manifest and (existing or stale):
            self.previous = self.previous or manifest.get("command")

    def _check_stopped(self) -> None:
        if self.stopped is not None:
            raise KeyboardInterrupt(f"stopped by signal {self.stopped}; nothing was written")

    def _write_manifest(self, files: list[str]) -> None:
        atomic_write_text(self.folder / MANIFEST_NAME, json.dumps(
            {"format": _MANIFEST_FORMAT, "command": self.command or shlex.join(sys.argv), "files": files},
            indent=1) + "\n")

    # ---------------------------------------------------------------- a file output
    def write_text(self, text: str) -> None:
        """Write the claimed file (UTF-8) through a temporary beside it and a rename, into the
        space reserved when it was claimed.

        Parameters
        ----------
        text : str
            The file's whole content.

        Raises
        ------
        OutputError
            An OS error; the old file, if any, is kept.
        """
        if self.kind != "file":
            raise TypeError("write_text() is for a file claim")
        self._check_stopped()
        data = text.encode("utf-8")
        existed = os.path.lexists(self.path)
        if self.reserve is not None and len(data) <= self.reserve.stat().st_size:
            tmp, self.reserve = self.reserve, None
            try:
                fd = os.open(tmp, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0))
                try:
                    os.ftruncate(fd, len(data))  # within the blocks already allocated
                    view = memoryview(data)
                    while view:
                        view = view[os.write(fd, view):]
                    os.fchmod(fd, file_mode())
                finally:
                    os.close(fd)
                os.replace(tmp, self.path)
            except OSError as exc:
                tmp.unlink(missing_ok=True)
                raise self._error(repr(str(self.path)), exc) from None
        else:
            self._release_reserve()
            try:
                atomic_write_text(self.path, text)
            except OSError as exc:
                raise self._error(repr(str(self.path)), exc) from None
        self.committed = True
        if existed:
            self.replaced = [self.path.name]

    def _release_reserve(self) -> None:
        if self.reserve is not None:
            self.reserve.unlink(missing_ok=True)
            self.reserve = None


def _output_name(name: str) -> str:
    """The output a writer's temporary file stands for (``.suspension-tmp-a.csv.x1y2`` -> ``a.csv``,
    ``.a.parquet.tmp`` -> ``a.parquet``)."""
    if name.startswith(TMP_PREFIX):
        return name[len(TMP_PREFIX):].rpartition(".")[0] or name
    if name.startswith("."):
        for tail in (".tmp", ".tmp.png"):
            if name.endswith(tail):
                return name[1:-len(tail)]
    return name


#: This process's claims by lock file: a flock belongs to one open file, so a claim nested in
#: another on the same place (the CLI's around a library call's) must be that claim, not a second
#: lock (which would refuse its own process). Process state, as the locks themselves are.
_CLAIMS: dict[str, OutputClaim] = {}


def _make_dirs(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; the ones made, outermost first."""
    made = []
    p = Path(os.path.abspath(folder))
    missing = []
    while not os.path.lexists(p):
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    for d in reversed(missing):
        try:
            os.mkdir(d)
        except FileExistsError:
            continue
        made.append(d)
    return made


def _remove_created(claim: OutputClaim) -> None:
    """Remove the folders a claim made, if they hold nothing but its own files (a refused or
    failed run leaves nothing)."""
    for d in reversed(claim.created):
        try:
            for p in d.iterdir():
                if p.name.startswith((TMP_PREFIX, _OLD_PREFIX)) or p.name == MANIFEST_NAME:
                    _remove(p)
            os.rmdir(d)
        except OSError:
            return


def _clean_stale(folder: Path) -> None:
    """Temporaries of a run that was killed (SIGKILL, a power cut): nobody holds them any more."""
    try:
        items = list(folder.iterdir())
    except OSError:
        return
    for p in items:
        if p.name.startswith((TMP_PREFIX, _OLD_PREFIX)):
            _remove(p)


@contextmanager
def claim_output(path: str | os.PathLike, *, kind: str = "dir", option: str = "--out", command: str | None = None,
                 files: Sequence[str] = (), sweep: bool = False, replaces: Callable[[Path], bool] | None = None,
                 replaces_what: str = "", reserve_bytes: int = 0) -> Iterator[OutputClaim]:
    """Hold an output folder (or file) for one run, from before any work to the end.

    Checks the place (:func:`check_out_dir` / :func:`check_out_file`), creates the folder, takes
    its lock (a second run into a held place is refused at once, naming the holder's pid and
    command), removes temporaries a killed run left there, and refuses before any work a
    ``files`` entry whose place is taken by a folder or a device, and a sweep's folder
    (``study.json``, ``chunks/``) unless ``sweep``. On the way out the lock is released; the
    folders the claim made are removed again if nothing was committed into them. A claim of a
    place this process holds already is the same claim.

    Parameters
    ----------
    path : str or PathLike
        The output folder (``kind="dir"``) or file (``kind="file"``).
    kind : {"dir", "file"}
    option : str
        The option's name, for messages.
    command : str, optional
        The holder's command line, shown to a run that is refused (default ``sys.argv``).
    files : sequence of str
        The names the run will write into the folder, checked now.
    sweep : bool
        The run is a sweep: it may write into a sweep's folder.
    replaces, replaces_what : callable and str
        For a file: an existing file is replaced only if ``replaces(path)`` (what it must be).
    reserve_bytes : int
        For a file: room reserved now (beside it) for :meth:`OutputClaim.write_text`, so a full
        disk is refused before a long computation, not after it.

    Yields
    ------
    OutputClaim

    Raises
    ------
    ParameterError
        The place cannot be written, is held by another run, holds a sweep, a name of ``files`` is
        taken by a folder, or there is no room for ``reserve_bytes``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> with claim_output(out) as claim, claim.writing() as tmp:
    ...     _ = (tmp / "a.txt").write_text("done")
    >>> sorted(p.name for p in out.iterdir())
    ['.suspension-run.json', 'a.txt']
    """
    shown = os.fspath(path)
    if kind == "dir":
        p = check_out_dir(path, option)
    elif kind == "file":
        p = check_out_file(path, option, replaces=replaces, replaces_what=replaces_what)
    else:
        raise ParameterError(f"kind = {kind!r}: must be 'dir' or 'file'")
    claim = OutputClaim(p, kind, option, command)
    try:
        key = os.path.realpath(claim.lock_path)
    except OSError:
        key = os.path.abspath(claim.lock_path)
    held = _CLAIMS
    if key in held:
        yield held[key]
        return

    def refuse(text: str) -> ParameterError:
        return ParameterError(f"{option} = {shown!r}: {text}")

    try:
        claim.created = _make_dirs(claim.folder)
    except OSError as exc:
        raise refuse(f"cannot be created ({exc.strerror})") from None
    try:
        claim.fd = _lock(claim.lock_path, refuse, command)
        held[key] = claim
        try:
            if kind == "dir":
                _clean_stale(claim.folder)
                _check_folder(claim, files, sweep, refuse)
            else:
                for p in claim.folder.glob(f"{TMP_PREFIX}{claim.path.name}.*"):  # a killed run's, for this file
                    p.unlink(missing_ok=True)
                if reserve_bytes:
                    claim.reserve = _reserve(claim, reserve_bytes, refuse)
            yield claim
        finally:
            held.pop(key, None)
            claim._release_reserve()
            _unlock(claim.fd, claim.lock_path)
    finally:
        if not claim.committed:
            _remove_created(claim)


def _check_folder(claim: OutputClaim, files: Sequence[str], sweep: bool, refuse: Callable[[str], Exception]) -> None:
    out = claim.folder
    if not sweep:
        marks = [n for n in SWEEP_FILES if os.path.lexists(out / n)]
        if marks:
            raise refuse(f"holds a sweep ({', '.join(marks)}); it is not replaced by another command: use another"
                         " folder, or remove it")
    for name in files:
        why = _in_the_way(out / name, name == "chunks")
        if why:
            raise refuse(f"{str(out / name)!r}: {why}, where this run writes a file; remove it or use another"
                         " folder")


def _reserve(claim: OutputClaim, n: int, refuse: Callable[[str], Exception]) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{claim.path.name}.", dir=claim.folder)
    try:
        try:
            if hasattr(os, "posix_fallocate"):
                os.posix_fallocate(fd, 0, n)
            else:
                os.write(fd, b"\0" * n)
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.ENOTSUP, errno.EINVAL):
                raise
            os.write(fd, b"\0" * n)  # no fallocate here: reserve by writing
    except OSError as exc:
        os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        raise refuse(f"no room for it ({n // 1024} kB) in {str(claim.folder)!r}: {exc.strerror}; free some"
                     " space or write elsewhere") from None
    os.close(fd)
    return Path(tmp)


@contextmanager
def atomic_dir(out: str | Path) -> Iterator[Path]:
    """Yield a temporary folder inside ``out``; on success move its files into ``out`` as one set.

    ``out`` is claimed (:func:`claim_output`) unless this process holds it already; on an
    exception nothing reaches ``out`` and the temporary folder is removed.

    Parameters
    ----------
    out : str or Path
        The output folder (created).

    Yields
    ------
    Path
        A hidden temporary folder inside ``out`` to write into.

    Raises
    ------
    ParameterError
        Before yielding, when ``out`` cannot be written or is held by another run; see
        :func:`claim_output`.
    OutputError
        An OS error while writing or committing (nothing is committed).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> with atomic_dir(out) as tmp:
    ...     _ = (tmp / "a.txt").write_text("done")
    >>> sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    ['a.txt']
    """
    with claim_output(out) as claim, claim.writing() as tmp:
        yield tmp


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file beside it and a rename.

    The file gets the mode a plain ``open(path, 'w')`` would give it (``0o666 & ~umask``);
    a missing parent folder is created. A failed write leaves the old file (if any) untouched.

    Parameters
    ----------
    path : str or Path
        The file.
    text : str
        Its whole content.

    Raises
    ------
    ParameterError
        ``path`` exists and is not a regular file (a device, a pipe, a socket): a rename would
        replace it.
    OSError
        The folder cannot be created or written in (the old file, if any, is kept).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "sub" / "note.txt"
    >>> atomic_write_text(p, "hello\\n")
    >>> p.read_text()
    'hello\\n'
    """
    path = Path(path)
    _check_not_special("path", str(path), path)  # a rename onto /dev/null would replace the device
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f"{TMP_PREFIX}{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, file_mode())  # mkstemp makes 0600: give the user's normal permissions
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = str(path)  # a failed write() names no file: this is the one
        raise


def _plain(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


def _first_non_finite(obj: Any, where: str = "") -> str | None:
    obj = _plain(obj) if not isinstance(obj, (dict, list, tuple, str, int, float, type(None))) else obj
    if isinstance(obj, float) and not math.isfinite(obj):
        return f"{where or 'value'} = {obj!r}"
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = _first_non_finite(v, f"{where}.{k}" if where else str(k))
            if hit:
                return hit
    if isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            hit = _first_non_finite(v, f"{where}[{i}]")
            if hit:
                return hit
    return None


def to_json(data: Any, what: str = "output", indent: int | None = 2, **kw: Any) -> str:
    """Strict JSON text of ``data`` (numpy scalars and arrays allowed).

    Parameters
    ----------
    data : Any
        Dicts, lists, numbers, strings, numpy scalars and arrays, Paths.
    what : str
        What is being written, for the message.
    indent : int, optional
        As :func:`json.dumps`; further keywords go to it too.

    Returns
    -------
    str
        The JSON text with a final newline.

    Examples
    --------
    >>> import numpy as np
    >>> to_json({"rms": np.float64(0.5), "n": np.arange(2)}, indent=None)
    '{"rms": 0.5, "n": [0, 1]}\\n'
    >>> to_json({"rms": float("nan")}, what="metrics.json")
    Traceback (most recent call last):
    ...
    suspension.exceptions.SimulationError: metrics.json: rms = nan is not a number; not written

    Raises
    ------
    SimulationError
        A NaN or infinity anywhere: a result that is not a number is never written as one.
    """
    try:
        return json.dumps(data, indent=indent, allow_nan=False, default=_plain, **kw) + "\n"
    except ValueError:
        hit = _first_non_finite(data) or "a value"
        raise SimulationError(f"{what}: {hit} is not a number; not written") from None


def _cell(v: Any, missing: str) -> Any:
    import numpy as np

    if v is None:
        return missing
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        # repr is the shortest text that reads back to the same float; NaN is no number to write
        return repr(float(v)) if math.isfinite(v) else missing
    if isinstance(v, np.integer):
        return int(v)
    return v


def table_text(table: Mapping[str, Any] | Sequence[Mapping[str, Any]], *, columns: Sequence[str] | None = None,
               missing: str = "") -> str:
    """CSV text of a table given as columns (``{name: 1-D array}``) or as rows (``[{name: value}]``).

    Parameters
    ----------
    table : mapping of str to array-like, or sequence of mappings
        Columns of equal length, or rows. Rows may lack keys: the header is every key any row has,
        in first-seen order, and a missing key is an empty cell.
    columns : sequence of str, optional
        The header and its order (default: the keys as given).
    missing : str
        The cell written for ``None`` and for a NaN or infinite float (default: empty, never 'nan').

    Returns
    -------
    str
        Header line and one line per row, ``\\n``-terminated; floats as ``repr`` (exact round
        trip), other values as ``str``, quoted only when they hold a comma, quote or newline.

    Raises
    ------
    ParameterError
        Columns of different lengths.

    Examples
    --------
    >>> print(table_text({"t_s": [0.0, 0.5], "force_n": [1.5, float("nan")]}), end="")
    t_s,force_n
    0.0,1.5
    0.5,
    >>> print(table_text([{"name": "a,b", "n": 3}, {"name": "c"}]), end="")
    name,n
    "a,b",3
    c,
    """
    if isinstance(table, Mapping):
        keys = list(columns) if columns is not None else list(table)
        # an array as Python scalars at once (tolist): the same cells, without a numpy call per cell
        cols = [c.tolist() if hasattr(c := table[k], "tolist") else list(c) for k in keys]
        lengths = {len(c) for c in cols}
        if len(lengths) > 1:
            shown = ", ".join(f"{k}: {len(c)}" for k, c in zip(keys, cols, strict=True))
            raise ParameterError(f"table columns = ({shown}): must all have the same length")
        rows: Iterator[Sequence[Any]] = zip(*cols, strict=True)
    else:
        keys = list(columns) if columns is not None else list(dict.fromkeys(k for r in table for k in r))
        rows = ([r.get(k) for k in keys] for r in table)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    w.writerows([_cell(v, missing) for v in row] for row in rows)
    return buf.getvalue()


def write_table(path: str | Path, table: Mapping[str, Any] | Sequence[Mapping[str, Any]], *,
                columns: Sequence[str] | None = None, missing: str = "") -> Path:
    """Write a table as CSV atomically (:func:`atomic_write_text`); see :func:`table_text`.

    Parameters
    ----------
    path : str or Path
        The CSV file (its folder is created if missing).
    table, columns, missing
        As for :func:`table_text`.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ParameterError
        Columns of different lengths (nothing is written).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = write_table(pathlib.Path(tempfile.mkdtemp()) / "t.csv", {"x": [1.0, 2.0]})
    >>> p.read_text()
    'x\\n1.0\\n2.0\\n'
    """
    text = table_text(table, columns=columns, missing=missing)
    atomic_write_text(path, text)
    return Path(path)


def write_json(path: str | Path, data: Any, **kw: Any) -> None:
    """Write ``data`` as strict JSON (see :func:`to_json`) atomically.

    Parameters
    ----------
    path : str or Path
        The file (its name is used in the message).
    data : Any
        As for :func:`to_json`; ``kw`` go to it as well.

    Raises
    ------
    SimulationError
        A NaN or infinity in ``data``; nothing is written.

    Examples
    --------
    >>> import tempfile, pathlib, json
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.json"
    >>> write_json(p, {"peak_m": 0.02})
    >>> json.loads(p.read_text())
    {'peak_m': 0.02}
    """
    atomic_write_text(path, to_json(data, what=Path(path).name, **kw))


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        64 hex digits.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "e"
    >>> _ = p.write_bytes(b"")
    >>> file_sha256(p)[:16]
    'e3b0c44298fc1c14'
    """
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ------------------------------------------------------------------------------------ provenance
def design_record(controller: Any) -> dict[str, Any] | None:
    """The design a controller flies: its preset's name, the membership it blends its rules by and
    its design hash (``None`` for a controller without a design).

    Parameters
    ----------
    controller : object
        A controller (a PDC controller made from a design has ``design_preset`` and ``membership``).

    Returns
    -------
    dict or None

    Examples
    --------
    >>> design_record(object()) is None
    True
    """
    preset = getattr(controller, "design_preset", None)
    if preset is None:
        return None
    mem = getattr(controller, "membership", None)
    membership = None if mem is None else {k: getattr(mem, k) for k in ("low_m", "high_m", "shape") if hasattr(mem, k)}
    return {"preset": preset, "membership": membership, "sha256": getattr(controller, "design_sha256", None)}


def provenance(config: Any = None, *, argv: Sequence[str] | None = None, controller: str | None = None,
               inner: str | None = None, controller_obj: Any = None, design_path: str | Path | None = None,
               design_sha256: str | None = None, road: Any = None, dt_s: float | None = None,
               duration_s: float | None = None, engine: str | None = None, **extra: Any) -> dict[str, Any]:
    """How a result was made: the block every command writes beside its results.

    Parameters
    ----------
    config : Config, optional
        The full configuration (vehicle, actuator, ARC); recorded as ``Config.to_dict()``.
    argv : the command line (without the program name); ``None``: not from the command line.
    controller, inner : names of the outer controller and inner loop.
    controller_obj : the controller object; its ``design_sha256`` is recorded when it has one.
    design_path : the design file given by the user; hashed when the controller carries no hash.
    design_sha256 : an explicit design hash (wins over the two above).
    road : a Road (recorded by ``describe()``) or an already plain description.
    dt_s, duration_s : RK4 step and simulated time (s).
    engine : ``"numpy"`` or ``"numba"`` (or a note when it varies by row).
    **extra : further entries, recorded as given.

    Returns
    -------
    dict
        ``suspension_version``, ``python``, ``numpy``, ``command``, ``argv``, ``config``,
        ``controller``, ``inner``, ``design_sha256``, ``road``, ``dt_s``, ``duration_s``,
        ``engine``, ``design`` (the preset and membership flown, :func:`design_record`, when the
        controller has a design) and ``extra``'s keys.

    Examples
    --------
    >>> from suspension.model.params import Config
    >>> prov = provenance(Config(), controller="lqr", inner="arc", dt_s=1e-3, duration_s=3.0)
    >>> prov["controller"], prov["config"]["vehicle"]["sprung_mass_kg"]
    ('lqr', 1300.0)
    """
    import platform

    import numpy as np

    sha = design_sha256
    if sha is None and controller_obj is not None:
        sha = getattr(controller_obj, "design_sha256", None)
    if sha is None and design_path is not None:
        try:
            sha = file_sha256(design_path)
        except OSError:  # already loaded once; a file gone since is not this block's to report
            sha = None
    if road is not None and hasattr(road, "describe"):
        road = road.describe()
    flown = design_record(controller_obj) if controller_obj is not None else None
    if flown is not None and "design" not in extra:
        extra = {"design": flown, **extra}
    return {
        "suspension_version": version(), "python": platform.python_version(), "numpy": np.__version__,
        "command": None if argv is None else shlex.join(["suspension", *argv]),
        "argv": None if argv is None else list(argv),
        "config": None if config is None else config.to_dict(),
        "controller": controller, "inner": inner, "design_sha256": sha, "road": road,
        "dt_s": dt_s, "duration_s": duration_s, "engine": engine, **extra,
    }

