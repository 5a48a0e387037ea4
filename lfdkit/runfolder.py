"""Run folders: what lfdkit may write, replace and delete inside ``--out``.

Plumbing only. The rules (user-facing summary in docs/getting-started.md, "The run folder"):

- A folder is an lfdkit run folder only if it holds lfdkit's marker :data:`RUN_MARKER`, a
  regular file (never followed through a symbolic link) in the format :data:`MARKER_FORMAT`.
  The marker records every file lfdkit wrote there (relative path, size, SHA-256) and every
  folder it made. A ``report.json`` alone proves nothing.
- lfdkit deletes only what the marker records and only while it is unchanged: a recorded file
  is removed only if it is still a regular file with the recorded size and digest, reached
  through real folders (no symbolic link on the way); a recorded folder only once it is empty
  (``rmdir``, never a recursive delete). Anything else, changed or not recorded, is kept and,
  when a new output needs its name, refused with one line.
- An existing non-empty folder without the marker is refused; ``allow_existing`` (CLI
  ``--allow-existing``) writes beside the files there, still deleting or replacing none.
- Outputs are written under fresh temporary names (:data:`TMP_PREFIX`, created exclusively, so
  never through a symbolic link), recorded in the marker, then moved into place; a name that
  exists and is not lfdkit's is never replaced. Nothing half-written ever has a final name.
- One run at a time: :data:`LOCK_FILE` holds an ``flock`` and the pid and task of the run; a
  second run is refused with a line naming them. A lock left by a dead process is taken over
  (the kernel released its ``flock``).
- ``report.json`` is removed when a rerun starts and written last (temporary name, then moved
  into place): it exists only after a successful run. The marker's ``state`` says what the
  last run did (``running``, ``succeeded``, ``failed`` with ``error``, ``interrupted``).

Interrupts: :func:`request_interrupt` (called by the CLI's SIGINT/SIGTERM handler) makes every
later write raise :class:`KeyboardInterrupt`, and :func:`in_critical_section` tells the handler
to wait while the marker or a rename is being written.
"""

from __future__ import annotations

import errno
import hashlib
import itertools
import json
import os
import shutil
import stat
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from lfdkit.errors import LfdkitError

try:  # POSIX; elsewhere the lock falls back to O_EXCL + pid
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

#: lfdkit's marker: records what lfdkit wrote into the folder.
RUN_MARKER = ".lfdkit-run.json"
#: the lock of the run writing into the folder (pid, task, start time).
LOCK_FILE = ".lfdkit-run.lock"
#: the marker's temporary name while it is rewritten.
MARKER_TMP = ".lfdkit-run.json.tmp"
#: written last, only by a successful run.
REPORT_FILE = "report.json"
MARKER_FORMAT = "lfdkit.run/1"
#: prefix of the temporary names outputs are written under before they are moved into place.
TMP_PREFIX = ".lfdkit-tmp-"
RESERVED = (RUN_MARKER, LOCK_FILE, MARKER_TMP)

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_counter = itertools.count(1)

# ---------------------------------------------------------------------------------------------
# interrupts

_interrupt = {"requested": False, "critical": 0}
_open_folders: list[RunFolder] = []


def request_interrupt() -> None:
    """Note that the process was asked to stop (SIGINT/SIGTERM): every later write of a run
    folder raises :class:`KeyboardInterrupt`, so no report is written after it."""
    _interrupt["requested"] = True


def reset_interrupt() -> None:
    """Forget an earlier :func:`request_interrupt` (the CLI calls this as it starts)."""
    _interrupt["requested"] = False


def interrupt_requested() -> bool:
    return bool(_interrupt["requested"])


def writing() -> bool:
    """Whether a run folder of this process is open (locked, possibly being written)."""
    return bool(_open_folders)


def in_critical_section() -> bool:
    """Whether the marker or a rename is being written right now (an interrupt should wait)."""
    return _interrupt["critical"] > 0


@contextmanager
def _critical(raise_pending: bool = True) -> Iterator[None]:
    _interrupt["critical"] += 1
    try:
        yield
    finally:
        _interrupt["critical"] -= 1
    if raise_pending and _interrupt["critical"] == 0 and _interrupt["requested"]:
        raise KeyboardInterrupt


def _check_interrupt() -> None:
    if _interrupt["requested"]:
        raise KeyboardInterrupt


# ---------------------------------------------------------------------------------------------
# writing one file without following symbolic links (also used by lfdkit.persist)


def _tmp_name(name: str) -> str:
    return f"{TMP_PREFIX}{os.getpid()}-{next(_counter)}-{name}"


def _with_path(exc: OSError, path: str | Path) -> OSError:
    """``exc`` naming ``path`` (the final name, not a temporary one)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


@contextmanager
def replacing_file(path: str | Path) -> Iterator[IO[bytes]]:
    """A binary file that replaces ``path`` when the block ends without an error.

    It is written under a fresh temporary name beside ``path`` (created exclusively, so never
    through a symbolic link) and renamed over ``path`` with ``os.replace``: a symbolic link at
    ``path`` is itself replaced and its target is never written; a reader sees the old or the
    new file, never half of one. On an error (or an interrupt) the temporary file is removed
    and ``path`` is unchanged. An :class:`OSError` names ``path``."""
    p = Path(path)
    tmp = p.with_name(_tmp_name(p.name))
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o666)
    except OSError as exc:
        raise _with_path(exc, p) from None
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
        os.replace(tmp, p)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise _with_path(exc, p) from None
    except BaseException:
        _unlink_quietly(tmp)
        raise


def write_file(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, never through a symbolic link (:func:`replacing_file`)."""
    with replacing_file(path) as f:
        f.write(data)


def _unlink_quietly(path: str | Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


# ---------------------------------------------------------------------------------------------
# paths inside a folder, opened through real folders only


def _parts(name: str) -> tuple[str, ...] | None:
    """The components of a relative output name (``policy/``, ``a/b.png``); None if unsafe."""
    if not isinstance(name, str) or not name.strip("/") or name.startswith("/") or "\\" in name:
        return None
    parts = tuple(p for p in name.split("/") if p)
    if any(p in (".", "..") for p in parts) or "\0" in name:
        return None
    return parts


def _open_dir_at(fd: int, parts: tuple[str, ...]) -> int:
    """A new fd of ``fd/parts...``, each component a real folder (OSError on a link or a file)."""
    cur = os.dup(fd)
    try:
        for p in parts:
            nxt = os.open(p, os.O_RDONLY | _DIRECTORY | _NOFOLLOW | _CLOEXEC, dir_fd=cur)
            os.close(cur)
            cur = nxt
    except BaseException:
        os.close(cur)
        raise
    return cur


def _lstat_at(fd: int, name: str) -> os.stat_result | None:
    try:
        return os.stat(name, dir_fd=fd, follow_symlinks=False)
    except FileNotFoundError:
        return None


def _digest_at(fd: int, name: str) -> dict[str, Any] | None:
    """``{"size", "sha256"}`` of the regular file ``name`` in folder ``fd`` (None if it is not one)."""
    st = _lstat_at(fd, name)
    if st is None or not stat.S_ISREG(st.st_mode):
        return None
    f = os.open(name, os.O_RDONLY | _NOFOLLOW | _CLOEXEC | _NONBLOCK, dir_fd=fd)
    try:
        fst = os.fstat(f)
        if not stat.S_ISREG(fst.st_mode) or (fst.st_dev, fst.st_ino) != (st.st_dev, st.st_ino):
            return None
        h = hashlib.sha256()
        while chunk := os.read(f, 1 << 20):
            h.update(chunk)
    finally:
        os.close(f)
    return {"size": fst.st_size, "sha256": h.hexdigest()}


def _kind(st: os.stat_result | None) -> str:
    if st is None:
        return "missing"
    if stat.S_ISLNK(st.st_mode):
        return "a symbolic link"
    if stat.S_ISDIR(st.st_mode):
        return "a folder"
    if stat.S_ISREG(st.st_mode):
        return "a file"
    return "a special file"


# ---------------------------------------------------------------------------------------------
# the run folder


class RunFolder:
    """The output folder of one run: checks, lock, marker, atomic outputs, clean-up.

    Life cycle (:func:`lfdkit.pipeline.run_task`): :meth:`begin` before any work (checks; an
    existing run folder is locked and its ``report.json`` removed), :meth:`prepare` once the
    demonstrations are loaded and checked (creates or locks the folder, removes the previous
    run's recorded outputs), then :meth:`output_file` / :meth:`output_dir` / :meth:`register`
    per output, and :meth:`close` with the outcome."""

    def __init__(self, path: str | Path, task: str, allow_existing: bool = False):
        self.path = Path(path)
        self.task = task
        self.allow_existing = allow_existing
        self.files: dict[str, dict[str, Any]] = {}  #: recorded files: relative path -> size, sha256
        self.dirs: list[str] = []  #: recorded folders lfdkit made (relative, no trailing /)
        self.pending: list[str] = []  #: temporary names (top level) being written
        self.artifacts: list[str] = []  #: this run's outputs (report's "artifacts")
        self.state = "running"
        self.error: str | None = None
        self.kept: list[str] = []  #: recorded outputs that had changed and were therefore kept
        self._root: int | None = None
        self._lock: int | None = None
        self._foreign: set[str] = set()  #: top-level names present before this run wrote anything
        self._prepared = False

    @property
    def locked(self) -> bool:
        """Whether this object holds the folder's lock (after :meth:`begin` on an lfdkit run folder)."""
        return self._lock is not None

    # -- messages ------------------------------------------------------------------------------
    def _error(self, text: str) -> LfdkitError:
        return LfdkitError(f"--out {self.path}: {text}")

    def _os_error(self, what: str, exc: OSError, name: str | None = None) -> LfdkitError:
        where = self.path / name if name else (exc.filename or self.path)
        return self._error(f"{what}: {where}: {exc.strerror or exc}")

    def _not_ours(self, name: str, st: os.stat_result | None = None) -> LfdkitError:
        kind = f" ({_kind(st)})" if st is not None else ""
        return self._error(f"{name}{kind} exists and lfdkit did not write it (or it was changed since); "
                           "lfdkit never deletes or replaces such files: move it away or choose another "
                           "folder")

    # -- life cycle ----------------------------------------------------------------------------
    def begin(self) -> None:
        """Checks before any work: refuse a path lfdkit cannot or must not write into. An
        existing run folder is locked (a running run refused) and its ``report.json`` removed."""
        out = self.path
        if out.exists() and not out.is_dir():
            raise self._error("exists and is not a folder")
        for parent in out.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise self._error(f"{parent} is a file, not a folder, so it cannot hold the output folder")
                break
        if not out.is_dir():
            return  # created by prepare(), after the demonstrations are checked
        with _critical():  # an interrupt waits until the folder is consistent (this is quick)
            self._open_root()
            with self._released_on_error():
                if self._classify() is None:
                    self._close_root()  # a new or foreign folder: nothing to lock or remove yet
                    return
                self._lock_and_adopt()
                self.state, self.error = "running", None
                self._save_marker()  # says "running" before report.json goes
                self._remove_report()
                self._save_marker()

    def prepare(self) -> None:
        """Create (or reuse) the folder, lock it, remove the previous run's recorded outputs and
        mark it; called once the demonstrations are loaded and checked."""
        with _critical():
            if self._root is None:
                try:
                    self.path.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise self._os_error("cannot create the output folder", exc) from None
                self._open_root()
                with self._released_on_error():
                    self._classify()  # its checks (a foreign folder is refused) before the lock
                    self._lock_and_adopt()
            try:
                self._remove_previous()
                assert self._root is not None
                self._foreign = {n for n in os.listdir(self._root) if n not in RESERVED}
                self.artifacts, self.state, self.error = [], "running", None
                self._save_marker()
            except OSError as exc:
                raise self._os_error("cannot prepare the output folder", exc) from None
            self._prepared = True

    @contextmanager
    def _released_on_error(self) -> Iterator[None]:
        """Release the folder (lock, descriptor) if the block fails; an OSError becomes one line."""
        try:
            yield
        except OSError as exc:
            self._release()
            raise self._os_error("cannot open the output folder", exc) from None
        except BaseException:
            self._release()
            raise

    def _lock_and_adopt(self) -> None:
        """Take the lock, classify the folder again (no other run can change it now) and adopt
        its marker's records."""
        self._take_lock()
        self._adopt(self._classify())

    def close(self, state: str, error: str | None = None) -> None:
        """Record what is there, remove temporary names, write the marker with ``state``
        (``succeeded``, ``failed``, ``interrupted``) and release the lock. Never raises an
        OSError (the error being raised, if any, says more)."""
        if self._root is None:
            return
        with _critical(raise_pending=False):
            try:
                if self._prepared:
                    for name in list(self.artifacts):
                        self._record_written(name)
                for tmp in list(self.pending):
                    self._remove_tmp(tmp)
                self.state, self.error = state, error
                self._save_marker()
            except OSError:
                pass
            finally:
                self._release()

    @contextmanager
    def session(self) -> Iterator[RunFolder]:
        """:meth:`begin` (unless it was called already: a folder claimed before validation, see
        ``lfdkit.cli``), the block, then :meth:`close` as ``succeeded``, ``failed`` (with the
        error's first line) or ``interrupted``."""
        try:
            if not self.locked:
                self.begin()
            yield self
        except KeyboardInterrupt:
            self.close("interrupted")
            raise
        except BaseException as exc:
            self.close("interrupted" if interrupt_requested() else "failed",
                       (str(exc).strip().splitlines() or [type(exc).__name__])[0])
            raise
        self.close("succeeded")

    # -- outputs -------------------------------------------------------------------------------
    def register(self, name: str) -> str:
        """Claim the output ``name`` (relative; a folder ends with ``/``) before a component
        writes it directly: refused if it exists and is not this run's. It is recorded at
        :meth:`close` (a folder: everything in it)."""
        _check_interrupt()
        parts = self._check_name(name)
        if name in self.artifacts:
            return name
        if self._root is not None and parts[0] not in self._this_run_tops():
            st = _lstat_at(self._root, parts[0])
            if st is not None:
                raise self._not_ours(parts[0] + ("/" if len(parts) > 1 else ""), st)
        self.artifacts.append(name)
        if self._prepared:
            with _critical():
                self._save_marker()
        return name

    @contextmanager
    def output_file(self, name: str) -> Iterator[Path]:
        """A path to write the top-level output file ``name`` to (a fresh temporary file); when
        the block ends it is recorded in the marker and moved to ``name``. Nothing has the final
        name unless the writer finished."""
        with self._output(name, is_dir=False) as tmp:
            yield tmp

    @contextmanager
    def output_dir(self, name: str) -> Iterator[Path]:
        """A fresh folder to write the top-level output folder ``name`` into; when the block ends
        every file in it is recorded and the folder moved to ``name``."""
        with self._output(name.rstrip("/"), is_dir=True) as tmp:
            yield tmp

    def write_report(self, data: bytes) -> None:
        """Write ``report.json`` last: the marker says ``succeeded`` before it is moved in."""
        with self._output(REPORT_FILE, is_dir=False, artifact=False, succeeded=True) as tmp:
            tmp.write_bytes(data)

    @contextmanager
    def _output(self, name: str, is_dir: bool, artifact: bool = True,
                succeeded: bool = False) -> Iterator[Path]:
        _check_interrupt()
        if not self._prepared or self._root is None:
            raise RuntimeError("RunFolder.prepare() must run before outputs are written")
        parts = self._check_name(name)
        if len(parts) != 1:
            raise self._error(f"{name}: outputs written through the run folder are top-level names")
        label = name + ("/" if is_dir else "")
        root = self._root
        st = _lstat_at(root, name)
        if st is not None:
            raise self._not_ours(label, st)
        tmp = _tmp_name(name)
        added = artifact and label not in self.artifacts
        try:
            with _critical():
                self.pending.append(tmp)
                if added:
                    self.artifacts.append(label)
                self._save_marker()
                if is_dir:
                    os.mkdir(tmp, dir_fd=root)
                else:
                    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC,
                                     0o666, dir_fd=root))
        except OSError as exc:
            self._forget(tmp, label if added else None, {}, [])
            raise self._os_error(f"cannot write {label}", exc, name) from None
        final_dir = self.path / name
        tmp_path = self.path / tmp
        records: dict[str, dict[str, Any]] = {}
        dirs: list[str] = []
        try:
            yield tmp_path
            _check_interrupt()
            with _critical():
                records, dirs = self._scan(tmp, name, is_dir)
                st = _lstat_at(root, name)
                if st is not None:
                    raise self._not_ours(label, st)
                self.files.update(records)  # recorded before the move: a kill after it loses nothing
                self.dirs.extend(d for d in dirs if d not in self.dirs)
                if succeeded:
                    self.state, self.error = "succeeded", None
                self._save_marker()
                self._move(tmp, name, is_dir)
                self.pending.remove(tmp)
                self._save_marker()
        except OSError as exc:
            if succeeded:
                self.state = "failed"
            self._forget(tmp, label if added else None, records, dirs)
            filename = str(exc.filename or "").replace(str(tmp_path), str(final_dir))
            raise self._error(f"cannot write {label}: {filename or final_dir}: "
                              f"{exc.strerror or exc}") from None
        except BaseException:
            if succeeded:
                self.state = "failed"
            self._forget(tmp, label if added else None, records, dirs)
            raise

    def _forget(self, tmp: str, label: str | None, records: dict[str, Any], dirs: list[str]) -> None:
        """After a failed output: remove its temporary name and whatever was recorded for it (the
        final name, if something is there, is not lfdkit's)."""
        if tmp not in self.pending:
            return  # moved into place: the records are right
        for key in records:
            self.files.pop(key, None)
        self.dirs = [d for d in self.dirs if d not in dirs]
        if label is not None and label in self.artifacts:
            self.artifacts.remove(label)
        with _critical(raise_pending=False):
            try:
                self._remove_tmp(tmp)
                self._save_marker()
            except OSError:
                pass

    def _move(self, tmp: str, name: str, is_dir: bool) -> None:
        """Move ``tmp`` to ``name`` without replacing anything that appeared meanwhile: a file by
        ``link`` + ``unlink`` (EEXIST if the name is taken), a folder by ``rename`` (which fails
        on a non-empty folder, a file or a link at the name)."""
        root = self._root
        assert root is not None
        if not is_dir:
            try:
                os.link(tmp, name, src_dir_fd=root, dst_dir_fd=root, follow_symlinks=False)
            except FileExistsError:
                raise self._not_ours(name) from None
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK):
                    raise
                os.rename(tmp, name, src_dir_fd=root, dst_dir_fd=root)  # no hard links here
            else:
                os.unlink(tmp, dir_fd=root)
        else:
            os.rename(tmp, name, src_dir_fd=root, dst_dir_fd=root)

    def _scan(self, tmp: str, name: str, is_dir: bool) -> tuple[dict[str, dict[str, Any]], list[str]]:
        """Records of what was written under ``tmp``, keyed by the final name."""
        root = self._root
        assert root is not None
        if not is_dir:
            rec = _digest_at(root, tmp)
            if rec is None:
                raise self._error(f"{name}: the writer did not leave a regular file")
            return {name: rec}, []
        records: dict[str, dict[str, Any]] = {}
        dirs = [name]
        for top, subdirs, filenames, fd in os.fwalk(tmp, dir_fd=root, follow_symlinks=False):
            rel = name + top[len(tmp):]
            for d in subdirs:
                if stat.S_ISLNK(os.stat(d, dir_fd=fd, follow_symlinks=False).st_mode):
                    raise self._error(f"{rel}/{d}: lfdkit does not write symbolic links into run folders")
                dirs.append(f"{rel}/{d}")
            for f in filenames:
                rec = _digest_at(fd, f)
                if rec is None:
                    raise self._error(f"{rel}/{f}: lfdkit writes only regular files into run folders")
                records[f"{rel}/{f}"] = rec
        return records, dirs

    def _record_written(self, name: str) -> None:
        """Record an output a component wrote directly (:meth:`register`, or a name appended to
        the artifacts), unless its top-level name was there before this run."""
        root = self._root
        parts = _parts(name)
        if root is None or parts is None or parts[0] in self._foreign or parts[0] in RESERVED:
            return
        rel = "/".join(parts)
        if rel in self.files or any(k.startswith(rel + "/") for k in self.files):
            return
        try:
            fd = _open_dir_at(root, parts[:-1])
        except OSError:
            return
        try:
            st = _lstat_at(fd, parts[-1])
            if st is None:
                return
            if stat.S_ISREG(st.st_mode):
                rec = _digest_at(fd, parts[-1])
                if rec is not None:
                    self.files[rel] = rec
            elif stat.S_ISDIR(st.st_mode):
                for d in itertools.accumulate(parts, lambda a, b: f"{a}/{b}"):
                    if d not in self.dirs:
                        self.dirs.append(d)
                for top, subdirs, filenames, dfd in os.fwalk(parts[-1], dir_fd=fd, follow_symlinks=False):
                    base = "/".join(parts[:-1] + (top,)) if len(parts) > 1 else top
                    for d in subdirs:
                        if stat.S_ISDIR(os.stat(d, dir_fd=dfd, follow_symlinks=False).st_mode):
                            self.dirs.append(f"{base}/{d}")
                    for f in filenames:
                        rec = _digest_at(dfd, f)
                        if rec is not None:
                            self.files[f"{base}/{f}"] = rec
        finally:
            os.close(fd)

    # -- internals -----------------------------------------------------------------------------
    def _check_name(self, name: str) -> tuple[str, ...]:
        parts = _parts(name)
        if parts is None or parts[0] in RESERVED or parts[0].startswith(TMP_PREFIX) or (
                parts[0] == REPORT_FILE and name != REPORT_FILE):
            raise self._error(f"{name!r} is not a name an output may have (relative, inside the folder, "
                              f"not one of lfdkit's own files)")
        return parts

    def _this_run_tops(self) -> set[str]:
        tops = {p[0] for p in map(_parts, self.artifacts) if p}
        return tops | {k.split("/")[0] for k in self.files}

    def _open_root(self) -> None:
        try:
            self._root = os.open(self.path, os.O_RDONLY | _DIRECTORY | _CLOEXEC)
        except OSError as exc:
            raise self._os_error("cannot open the output folder", exc) from None
        _open_folders.append(self)

    def _close_root(self) -> None:
        if self._root is not None:
            os.close(self._root)
            self._root = None
        if self in _open_folders:
            _open_folders.remove(self)

    def _read_marker(self) -> dict[str, Any] | None:
        root = self._root
        assert root is not None
        st = _lstat_at(root, RUN_MARKER)
        if st is None:
            return None
        if not stat.S_ISREG(st.st_mode):
            raise self._error(f"{RUN_MARKER} is {_kind(st)}, not lfdkit's marker; lfdkit does not follow "
                              "or replace it: remove it or choose another folder")
        try:
            fd = os.open(RUN_MARKER, os.O_RDONLY | _NOFOLLOW | _CLOEXEC | _NONBLOCK, dir_fd=root)
            with os.fdopen(fd, "rb") as f:
                data = json.loads(f.read(1 << 24).decode("utf-8"))
        except (OSError, ValueError) as exc:
            raise self._error(f"{RUN_MARKER} is not a readable lfdkit marker ({exc}); lfdkit will not "
                              "trust or replace it: remove it or choose another folder") from None
        if not isinstance(data, dict) or (data.get("format") != MARKER_FORMAT
                                          and not isinstance(data.get("artifacts"), list)):
            raise self._error(f"{RUN_MARKER} is not an lfdkit marker (format {MARKER_FORMAT!r}); lfdkit "
                              "will not trust or replace it: remove it or choose another folder")
        return data

    def _classify(self) -> dict[str, Any] | None:
        """The marker (None: not a run folder); refuses a folder lfdkit must not write into."""
        root = self._root
        assert root is not None
        if self._lock is None:
            self._refuse_if_locked()
        marker = self._read_marker()
        if marker is None:
            names = [n for n in os.listdir(root) if not (n == LOCK_FILE and self._lock is not None)]
            if names and not self.allow_existing:
                raise self._error(
                    f"the folder holds files that are not an lfdkit run (no {RUN_MARKER}); choose a new or "
                    "empty folder, or pass --allow-existing to write beside them (lfdkit never deletes or "
                    "replaces files it did not write)")
            for reserved in (MARKER_TMP, *([] if self._lock is not None else [LOCK_FILE])):
                st = _lstat_at(root, reserved)
                if st is not None:
                    raise self._not_ours(reserved, st)
            if REPORT_FILE in names:
                raise self._not_ours(REPORT_FILE, _lstat_at(root, REPORT_FILE))
        return marker

    def _adopt(self, marker: dict[str, Any] | None) -> None:
        """Take the records of an earlier run from its marker (a marker of an older lfdkit, or
        entries that are not well-formed, record nothing: those files are kept)."""
        self.files, self.dirs, self.pending = {}, [], []
        if marker is None or marker.get("format") != MARKER_FORMAT:
            self.artifacts = []
            return
        files = marker.get("files")
        if isinstance(files, dict):
            for rel, rec in files.items():
                if (_parts(rel) is not None and isinstance(rec, dict) and isinstance(rec.get("size"), int)
                        and isinstance(rec.get("sha256"), str)):
                    self.files["/".join(_parts(rel) or ())] = {"size": rec["size"], "sha256": rec["sha256"]}
        for key, target in (("dirs", self.dirs), ("pending", self.pending)):
            listed = marker.get(key)
            if isinstance(listed, list):
                target.extend(n for n in listed if isinstance(n, str) and _parts(n) is not None)
        self.pending = [p for p in self.pending if "/" not in p and p.startswith(TMP_PREFIX)]
        art = marker.get("artifacts")
        self.artifacts = [a for a in art if isinstance(a, str)] if isinstance(art, list) else []

    def _remove_report(self) -> None:
        """Remove the previous ``report.json`` if lfdkit wrote it; refuse a foreign one."""
        root = self._root
        assert root is not None
        st = _lstat_at(root, REPORT_FILE)
        if st is None:
            self.files.pop(REPORT_FILE, None)
            return
        if not self._remove_recorded(REPORT_FILE):
            raise self._not_ours(REPORT_FILE, st)

    def _remove_recorded(self, rel: str) -> bool:
        """Delete the recorded file ``rel`` if it is unchanged; True if it is gone."""
        root = self._root
        assert root is not None
        rec = self.files.get(rel)
        parts = _parts(rel)
        if rec is None or parts is None:
            return False
        try:
            fd = _open_dir_at(root, parts[:-1])
        except FileNotFoundError:
            self.files.pop(rel, None)
            return True
        except OSError:  # a link or a file on the way: not the folder lfdkit made
            self.files.pop(rel, None)
            self.kept.append(rel)
            return False
        try:
            st = _lstat_at(fd, parts[-1])
            if st is None:
                self.files.pop(rel, None)
                return True
            if _digest_at(fd, parts[-1]) != rec:
                self.files.pop(rel, None)
                self.kept.append(rel)
                return False
            os.unlink(parts[-1], dir_fd=fd)
            self.files.pop(rel, None)
            return True
        finally:
            os.close(fd)

    def _remove_previous(self) -> None:
        """Delete the previous run's recorded, unchanged files, then its folders once empty."""
        root = self._root
        assert root is not None
        for tmp in list(self.pending):
            self._remove_tmp(tmp)
        for rel in sorted(self.files, key=lambda r: -r.count("/")):
            self._remove_recorded(rel)
        for rel in sorted(set(self.dirs), key=lambda r: -r.count("/")):
            parts = _parts(rel)
            if parts is None:
                continue
            try:
                fd = _open_dir_at(root, parts[:-1])
            except OSError:
                continue
            try:
                os.rmdir(parts[-1], dir_fd=fd)
            except OSError as exc:  # not empty (the user's files are in it), a link, gone
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOENT, errno.ENOTDIR):
                    raise
            finally:
                os.close(fd)
        self.dirs = []
        self.files = {}  # what is left had changed: the user's now

    def _remove_tmp(self, tmp: str) -> None:
        """Remove a temporary name lfdkit created exclusively (a folder with what is in it)."""
        root = self._root
        assert root is not None
        st = _lstat_at(root, tmp)
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                shutil.rmtree(tmp, dir_fd=root)  # fd-based: never follows links inside
            else:
                os.unlink(tmp, dir_fd=root)
        if tmp in self.pending:
            self.pending.remove(tmp)

    def _save_marker(self) -> None:
        root = self._root
        assert root is not None
        marker = {
            "format": MARKER_FORMAT,
            "lfdkit_version": _version(),
            "task": self.task,
            "state": self.state,
            **({"error": self.error} if self.error else {}),
            "artifacts": list(self.artifacts),
            "files": dict(sorted(self.files.items())),
            "dirs": sorted(set(self.dirs)),
            "pending": list(self.pending),
        }
        data = (json.dumps(marker, indent=2) + "\n").encode("utf-8")
        st = _lstat_at(root, MARKER_TMP)
        if st is not None and stat.S_ISREG(st.st_mode):
            os.unlink(MARKER_TMP, dir_fd=root)  # left by a killed run of this (locked) folder
        fd = os.open(MARKER_TMP, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o666,
                     dir_fd=root)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.rename(MARKER_TMP, RUN_MARKER, src_dir_fd=root, dst_dir_fd=root)
        except BaseException:
            try:
                os.unlink(MARKER_TMP, dir_fd=root)
            except OSError:
                pass
            raise

    # -- the lock --------------------------------------------------------------------------------
    def _lock_info(self, fd: int) -> str:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            info = json.loads(os.read(fd, 4096).decode("utf-8"))
            started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(info.get("started", 0))))
            return f"pid {int(info['pid'])}, task {str(info.get('task'))!r}, started {started}"
        except (OSError, ValueError, KeyError, TypeError):
            return "unknown pid"

    def _running(self, info: str) -> LfdkitError:
        return self._error(f"another lfdkit run is writing into this folder ({info}); wait for it to "
                           "finish or choose another folder")

    def _refuse_if_locked(self) -> None:
        root = self._root
        assert root is not None
        st = _lstat_at(root, LOCK_FILE)
        if st is None or not stat.S_ISREG(st.st_mode) or fcntl is None:
            return
        try:
            fd = os.open(LOCK_FILE, os.O_RDONLY | _NOFOLLOW | _CLOEXEC | _NONBLOCK, dir_fd=root)
        except OSError:
            return
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                raise self._running(self._lock_info(fd)) from None
        finally:
            os.close(fd)

    def _take_lock(self) -> None:
        root = self._root
        assert root is not None
        for _ in range(20):
            try:
                fd = os.open(LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o666,
                             dir_fd=root)
            except FileExistsError:
                st = _lstat_at(root, LOCK_FILE)
                if st is None:
                    continue
                if not stat.S_ISREG(st.st_mode):
                    raise self._not_ours(LOCK_FILE, st) from None
                try:
                    fd = os.open(LOCK_FILE, os.O_RDWR | _NOFOLLOW | _CLOEXEC | _NONBLOCK, dir_fd=root)
                except FileNotFoundError:
                    continue
                if fcntl is None and _pid_alive(fd):  # pragma: no cover
                    info = self._lock_info(fd)
                    os.close(fd)
                    raise self._running(info)
            except OSError as exc:
                raise self._os_error("cannot create the lock", exc, LOCK_FILE) from None
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    info = self._lock_info(fd)
                    os.close(fd)
                    raise self._running(info) from None
                now = _lstat_at(root, LOCK_FILE)
                mine = os.fstat(fd)
                if now is None or (now.st_dev, now.st_ino) != (mine.st_dev, mine.st_ino):
                    os.close(fd)  # the holder removed it as we opened it: try again
                    continue
            info = json.dumps({"pid": os.getpid(), "task": self.task, "started": time.time()}).encode()
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, info)
            self._lock = fd
            return
        raise self._error("cannot take the lock: it keeps changing")

    def _release(self) -> None:
        if self._lock is not None and self._root is not None:
            try:
                os.unlink(LOCK_FILE, dir_fd=self._root)
            except OSError:
                pass
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None
        self._close_root()


def _pid_alive(fd: int) -> bool:  # pragma: no cover (only without fcntl)
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        pid = int(json.loads(os.read(fd, 4096).decode("utf-8"))["pid"])
        os.kill(pid, 0)
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return True


def _version() -> str:
    from lfdkit import __version__

    return __version__
