"""Every file a user hands in is read here: :func:`read_input`.

A config, a study, a road CSV, a design file, a chunk or ``study.json`` of a sweep folder: each is
checked with ``os.stat`` before it is opened (a regular file, at most :data:`MAX_INPUT_BYTES` of
its kind), opened with ``O_NONBLOCK`` (so a FIFO swapped in after the check never blocks) and read
up to that limit, never more. ``/dev/zero``, a FIFO, a socket or a folder is refused in one
:class:`~suspension.exceptions.ParameterError` naming the file, before anything is read.
"""

from __future__ import annotations

import errno
import os
import stat

from suspension.exceptions import ParameterError

__all__ = ["read_input", "check_input_file", "MAX_INPUT_BYTES"]

_MB = 1 << 20
#: The largest file of each kind that is read, in bytes. A config or study is a few kB, a design
#: about 0.1 MB; a road CSV of 2 million rows (40 km at 2 cm) is about 60 MB.
MAX_INPUT_BYTES: dict[str, int] = {"config": 4 * _MB, "study": 4 * _MB, "road": 64 * _MB, "design": 16 * _MB,
                                   "chunk": 64 * _MB, "study metadata": 16 * _MB}
_DEFAULT_MAX = 16 * _MB


def _kind_of(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _size(n: int) -> str:
    return f"{n / _MB:.3g} MB" if n >= _MB // 10 else f"{n} bytes"


def check_input_file(path: str | os.PathLike, what: str, max_bytes: int | None = None) -> os.stat_result:
    """Refuse an input that is not a regular file of at most ``max_bytes``, without opening it.

    Parameters
    ----------
    path : str or PathLike
        The file.
    what : str
        Its kind, for the message and the default limit (``config``, ``study``, ``road``, ``design``...).
    max_bytes : int, optional
        The limit; default :data:`MAX_INPUT_BYTES` of ``what`` (16 MB for another kind); ``0``: none.

    Returns
    -------
    os.stat_result

    Raises
    ------
    ParameterError
        ``<what> file 'PATH': ...``: missing or unreadable, a folder, a device, a FIFO, a socket, or
        larger than the limit.

    Examples
    --------
    >>> check_input_file("/dev/zero", "config")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: config file '/dev/zero': is a character device, not a regular file; ...
    """
    where = f"{what} file {os.fspath(path)!r}"
    limit = MAX_INPUT_BYTES.get(what, _DEFAULT_MAX) if max_bytes is None else max_bytes
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ParameterError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(f"{where}: is {_kind_of(st.st_mode)}, not a regular file; give a {what} file")
    if limit and st.st_size > limit:
        raise ParameterError(f"{where}: is {_size(st.st_size)}; a {what} file may be at most {_size(limit)}")
    return st


def read_input(path: str | os.PathLike, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of a file a user hands in, checked before it is opened and read up to a limit.

    Parameters
    ----------
    path : str or PathLike
        The file.
    what : str
        Its kind (``config``, ``study``, ``road``, ``design``, ``chunk`` ...): names it in messages
        and picks its limit in :data:`MAX_INPUT_BYTES`.
    max_bytes : int, optional
        Another limit (bytes); ``0``: none.

    Returns
    -------
    bytes
        The whole file.

    Raises
    ------
    ParameterError
        See :func:`check_input_file`; also a file that grows past the limit while it is read, or
        that turns into something else between the check and the read.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "c.toml"
    >>> _ = p.write_text("[vehicle]\\n")
    >>> read_input(p, "config")
    b'[vehicle]\\n'
    >>> read_input(p.parent, "config")
    Traceback (most recent call last):
    ...
    suspension.exceptions.ParameterError: config file '...': is a folder, not a regular file; give a config file
    """
    where = f"{what} file {os.fspath(path)!r}"
    limit = MAX_INPUT_BYTES.get(what, _DEFAULT_MAX) if max_bytes is None else max_bytes
    check_input_file(path, what, limit)
    try:
        # O_NONBLOCK: a FIFO put in its place after the check opens at once instead of waiting
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ParameterError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # swapped between the check and the open
            raise ParameterError(f"{where}: is {_kind_of(st.st_mode)}, not a regular file; give a {what} file")
        chunks, n = [], 0
        while True:
            try:
                b = os.read(fd, 1 << 20)
            except OSError as exc:
                if exc.errno == errno.EINTR:
                    continue
                raise ParameterError(f"{where}: cannot be read ({exc.strerror or type(exc).__name__})") from None
            if not b:
                break
            chunks.append(b)
            n += len(b)
            if limit and n > limit:  # a file that grows as it is read (a log, /proc): never without bound
                raise ParameterError(f"{where}: is more than {_size(limit)}; a {what} file may be at most"
                                     f" {_size(limit)}")
        return b"".join(chunks)
    finally:
        os.close(fd)

