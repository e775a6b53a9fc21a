"""Atomic file output (temporary file in the same folder + rename) and owned output folders.

Owned folders (:func:`claim_folder`, :func:`staged_folder`): a study's output folder is made
for one command and one study identity, recorded in ``manifest.json`` (created exclusively:
hard link of a complete temporary file, so two runs can never both create it). While a run
writes, it holds an advisory lock (``fcntl.flock``) on ``.flexjoint.lock``, whose content
names the owner (pid, host, command, start time); the kernel releases the lock when the
process dies, so a stale lock of a killed run is simply taken over; a run that ends
(success or error) removes the lock file (no empty ``.flexjoint.lock`` stays behind; a
taker checks that the file it locked is still the folder's). Another run into a
folder that is in use, or that holds another command's or another study's manifest, is
refused (:class:`FolderConflictError`, an ``InvalidParameterError``: exit 2, one line
naming the owner). Temporaries left by a kill (``.*.tmp``) are removed at the start.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import os
import shutil
import socket
import stat
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flexjoint.errors import InvalidParameterError

__all__ = [
    "atomic_write_bytes", "atomic_write_text", "atomic_write_json", "json_default",
    "FolderConflictError", "FolderInUseError", "FolderClaim", "claim_folder", "staged_folder",
    "identity_hash",
    "clean_stale_temporaries", "read_folder_manifest", "refuse_foreign_folder", "read_toml",
    "captured_native_stderr",
    "MANIFEST_NAME", "LOCK_NAME",
]

MANIFEST_NAME = "manifest.json"
LOCK_NAME = ".flexjoint.lock"
_FOLDER_FORMAT = "flexjoint-folder/1"


def _default_file_mode() -> int:
    """Permission bits a plain ``open()`` gives a new file: 0o666 minus the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` so that readers never see a truncated file.

    The temporary file gets the permissions a plain ``open()`` would give
    (``mkstemp`` alone would leave it 0o600).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:  # name the file the caller asked for, not the temporary one
        raise type(exc)(exc.errno, exc.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            os.fchmod(fh.fileno(), _default_file_mode())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.filename is None:  # e.g. ENOSPC: name the file
            raise type(exc)(exc.errno, exc.strerror, str(path)) from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` hook for numpy scalars/arrays and dataclass-likes."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if hasattr(obj, "to_dict"):
        return obj.to_dict()
    raise TypeError(f"cannot serialise {type(obj).__name__} to JSON")


def atomic_write_json(path: str | os.PathLike, obj: Any) -> Path:
    return atomic_write_text(
        path, json.dumps(obj, indent=2, sort_keys=True, default=json_default) + "\n"
    )


def read_toml(path: str | os.PathLike, what: str = "config file") -> dict[str, Any]:
    """Read a TOML file given by the user: the one reader of every ``--config``.

    Every way the file can be bad -- missing, a folder, unreadable, not UTF-8, not TOML,
    nested so deep that the parser recurses out (``[[[[...]]]]``), a number Python cannot
    hold -- is an :class:`InvalidParameterError` (exit 2) of one line naming the file.
    """
    import tomllib

    p = Path(path)
    if str(path).strip() == "":
        raise InvalidParameterError(f"{what} needs a file name, got ''; pass a .toml file")
    name = f"{what} {str(p)!r}"
    try:
        mode = p.stat().st_mode
    except OSError:
        mode = None         # missing or unreadable: the open below names it
    if mode is not None and not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        # a FIFO or a device would block or never end: refuse before opening it
        raise InvalidParameterError(f"{name} is not a regular file; pass a .toml file")
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InvalidParameterError(f"{name} not found; pass an existing .toml file") from None
    except IsADirectoryError:
        raise InvalidParameterError(f"{name} is a directory; pass a .toml file") from None
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        raise InvalidParameterError(f"{name} is not valid TOML: {msg}") from None
    except RecursionError:
        raise InvalidParameterError(
            f"{name} nests arrays or tables too deeply to be read; flatten it (a flexjoint "
            "config is at most two levels deep)") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or " ".join(str(exc).split())
        raise InvalidParameterError(f"{name} cannot be read ({reason})") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise InvalidParameterError(
            f"{name} holds a value Python cannot read ({' '.join(str(exc).split())[:120]}); "
            "use a number of sensible size") from None


@contextlib.contextmanager
def captured_native_stderr() -> Iterator[list[str]]:
    """Collect what native code (a C++ parser) writes to file descriptor 2 instead of
    letting it spill onto the user's terminal; yields a list that receives the lines when
    the block ends (also on an exception), for the caller's one-line error."""
    import sys

    lines: list[str] = []
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(ln.strip() for ln in tmp.read().decode("utf-8", "replace")
                         .splitlines() if ln.strip())


# ------------------------------------------------------------------------- owned folders
class FolderConflictError(InvalidParameterError):
    """The output folder is in use, or belongs to another command or study (exit 2)."""


class FolderInUseError(FolderConflictError):
    """Another live process holds the folder's lock (exit 2)."""


def identity_hash(identity: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON of ``identity`` (same as ``config.config_hash``)."""
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"), allow_nan=False,
                      default=json_default)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _canonical(obj: Any) -> Any:
    """``obj`` as it reads back from JSON (tuples -> lists, numpy scalars -> numbers)."""
    return json.loads(json.dumps(obj, sort_keys=True, allow_nan=False, default=json_default))


def clean_stale_temporaries(folder: str | os.PathLike, *, depth: int = 2) -> list[Path]:
    """Remove ``.*.tmp`` files (left by a kill during an atomic write) in ``folder`` and
    its subfolders down to ``depth``; returns the removed paths. Call it only while owning
    the folder (a live writer's temporary would otherwise be removed)."""
    root = Path(folder)
    removed: list[Path] = []
    if not root.is_dir():
        return removed
    level = [root]
    for _ in range(depth):
        nxt = []
        for d in level:
            for p in d.iterdir():
                if p.is_dir() and not p.is_symlink():
                    nxt.append(p)
                elif p.name.startswith(".") and p.name.endswith(".tmp"):
                    p.unlink(missing_ok=True)
                    removed.append(p)
        level = nxt
    return removed


def read_folder_manifest(folder: str | os.PathLike) -> dict[str, Any] | None:
    """The owned-folder manifest of ``folder`` (None if it has none); raises if unreadable."""
    path = Path(folder) / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise FolderConflictError(
            f"cannot read {str(path)!r} ({exc}); the folder's owner is unknown: choose "
            "another folder") from None
    if not isinstance(data, dict) or data.get("format") != _FOLDER_FORMAT:
        raise FolderConflictError(
            f"{str(path)!r} is not a flexjoint folder manifest ({_FOLDER_FORMAT}); choose "
            "another folder")
    return data


def _owner_text(manifest: Mapping[str, Any]) -> str:
    seed = manifest.get("seed")
    return (f"'flexjoint {manifest.get('command')}'"
            + ("" if seed is None else f" (seed {seed})")
            + f", study {str(manifest.get('study_hash', '?'))[:12]}")


def _diff(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        out: list[str] = []
        for k in sorted(set(old) | set(new), key=str):
            out += _diff(old.get(k), new.get(k), f"{prefix}{k}.")
        return out
    return [] if old == new else [f"{prefix[:-1] or 'value'}: {old!r} -> {new!r}"]


def refuse_foreign_folder(folder: str | os.PathLike, command: str, *,
                          option: str = "--out") -> None:
    """Raise :class:`FolderConflictError` if ``folder`` is owned by another command.

    For commands that write a few files into a user's folder (``track --plot DIR/x.png``,
    ``compare --out DIR``): they must not overwrite a study folder's files.
    """
    manifest = read_folder_manifest(folder)
    if manifest is not None and manifest.get("command") != command:
        raise FolderConflictError(
            f"{option} {str(folder)!r} belongs to {_owner_text(manifest)}; 'flexjoint "
            f"{command}' does not write into it: choose another folder")


@dataclass
class FolderClaim:
    """An output folder owned by this process (see :func:`claim_folder`).

    Attributes
    ----------
    path : pathlib.Path
    manifest : dict
        The folder's manifest (command, identity, study_hash, seed, version).
    resumed : bool
        True when the folder already held this study (a resume), False when created.
    removed_temporaries : list of pathlib.Path
    """

    path: Path
    manifest: dict[str, Any]
    resumed: bool
    removed_temporaries: list[Path] = field(default_factory=list)
    _fd: int | None = field(default=None, repr=False)

    @property
    def study_hash(self) -> str:
        return str(self.manifest["study_hash"])

    def release(self) -> None:
        """Give the folder up (removes the lock file, then releases its lock)."""
        if self._fd is not None:
            _unlock(self._fd, self.path / LOCK_NAME)
            self._fd = None

    def __enter__(self) -> FolderClaim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:  # pragma: no cover - safety net
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._fd)


def _lock(folder: Path, command: str, option: str) -> int:
    """Take the folder's lock (non-blocking) and write the owner into it; return the fd.

    The previous owner removes the lock file when it ends: a lock taken on a file that is
    no longer the folder's lock file (removed between our open and our flock) is retried
    on the new one, so two processes never both hold the folder.
    """
    import fcntl

    path = folder / LOCK_NAME
    for _ in range(100):
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                owner = json.loads(os.pread(fd, 4096, 0).decode("utf-8") or "{}")
            except ValueError:
                owner = {}
            os.close(fd)
            who = (f"pid {owner.get('pid')} on {owner.get('host')}, "
                   f"'flexjoint {owner.get('command')}' since {owner.get('started_utc')}"
                   if owner else "a process that is starting")
            raise FolderInUseError(
                f"{option} {str(folder)!r} is in use by a running study ({who}); wait for it "
                "to finish or choose another folder") from None
        if _same_file(fd, path):
            break
        os.close(fd)                 # locked a lock file its owner had just removed: retry
    else:  # pragma: no cover - a hundred owners in a row removed the file under us
        raise FolderConflictError(f"{option} {str(folder)!r}: cannot take its lock; retry")
    info = {"pid": os.getpid(), "host": socket.gethostname(), "command": command,
            "started_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(info, sort_keys=True).encode("utf-8"), 0)
    return fd


def _same_file(fd: int, path: Path) -> bool:
    try:
        a, b = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def _unlock(fd: int, path: Path | None = None) -> None:
    """Remove the lock file ``path`` (if it is still the one ``fd`` holds), release, close."""
    import fcntl

    if path is not None and _same_file(fd, path):
        with contextlib.suppress(OSError):
            os.unlink(path)
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


def _create_exclusive(path: Path, obj: Any) -> bool:
    """Create ``path`` with ``obj`` (JSON) only if it does not exist; False if it did."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(obj, indent=2, sort_keys=True, default=json_default) + "\n")
            os.fchmod(fh.fileno(), _default_file_mode())
            fh.flush()
            os.fsync(fh.fileno())
        try:
            os.link(tmp, path)           # atomic and exclusive: fails if path exists
        except FileExistsError:
            return False
        return True
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _make_folder(folder: Path, option: str) -> None:
    if folder.exists() and not folder.is_dir():
        raise InvalidParameterError(
            f"{option} {str(folder)!r} is a file, not a directory; pass a folder path")
    if str(folder).strip() in ("", "."):
        raise InvalidParameterError(
            f"{option} must name a folder (got {str(folder)!r}); pass e.g. {option} runs/study")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParameterError(
            f"{option} {str(folder)!r} cannot be created ({exc.strerror or exc}); pass a "
            "writable folder path") from None


def claim_folder(folder: str | os.PathLike, *, command: str, identity: Mapping[str, Any],
                 seed: int | None = None, resume: bool = False, option: str = "--out",
                 allow_same: bool = False) -> FolderClaim:
    """Own ``folder`` for one run of ``command`` with study ``identity``.

    Creates the folder if needed, takes its lock (refused if another live process holds
    it; a dead owner's lock is taken over), removes stale temporaries, then

    * no manifest: the folder must be empty (else refused: unknown content); the manifest
      ``{command, identity, study_hash, seed, version}`` is created exclusively;
    * a manifest of another command, or of another study identity: refused, naming the
      owner (and what differs);
    * the same study: allowed with ``resume`` (or ``allow_same``: rewrite the same
      results), else refused ("pass --resume").

    Parameters
    ----------
    folder : path
    command : str
        Name of the owning command (``"montecarlo"``, ``"sweep"``, ``"reproduce"``, ...).
    identity : mapping, JSON-serialisable
        Everything that determines the results (config, seed, sizes, version).
    seed : int, optional
        Recorded in the manifest (named in refusals).
    resume : bool
        Continue the study already in the folder.
    option : str
        How the folder was given (named in errors).
    allow_same : bool
        Accept the same study without ``resume`` (commands that rewrite their outputs).

    Returns
    -------
    FolderClaim
        Hold it (context manager) for the run's life.

    Raises
    ------
    FolderConflictError
    InvalidParameterError
        Not a folder / cannot be created.
    """
    from flexjoint._version import __version__

    folder = Path(folder)
    _make_folder(folder, option)
    ident = _canonical(dict(identity))
    digest = identity_hash(ident)
    fd = _lock(folder, command, option)
    try:
        removed = clean_stale_temporaries(folder)
        old = read_folder_manifest(folder)
        if old is None:
            others = sorted(p.name for p in folder.iterdir() if p.name != LOCK_NAME)
            if others:
                shown = ", ".join(repr(n) for n in others[:3]) + (" ..." if len(others) > 3
                                                                  else "")
                raise FolderConflictError(
                    f"{option} {str(folder)!r} is not empty ({len(others)} entries: {shown}) "
                    f"and holds no flexjoint manifest, so its content cannot be trusted for "
                    f"'flexjoint {command}'; choose an empty or new folder")
            manifest = {"format": _FOLDER_FORMAT, "command": command, "identity": ident,
                        "study_hash": digest, "seed": seed, "version": __version__}
            if not _create_exclusive(folder / MANIFEST_NAME, manifest):
                raise FolderConflictError(  # pragma: no cover - excluded by the lock
                    f"{option} {str(folder)!r}: another run created its manifest first; "
                    "choose another folder")
            return FolderClaim(folder, manifest, False, removed, fd)
        if old.get("command") != command:
            raise FolderConflictError(
                f"{option} {str(folder)!r} belongs to {_owner_text(old)}; 'flexjoint "
                f"{command}' does not write into it: choose another folder")
        if old.get("study_hash") != digest or old.get("identity") != ident:
            what = "; ".join(_diff(old.get("identity"), ident)[:4]) or "identity"
            raise FolderConflictError(
                f"{option} {str(folder)!r} holds a run of {_owner_text(old)} whose "
                f"configuration differs ({what}); rerun with its settings (and --resume) or "
                "choose another folder")
        if not (resume or allow_same):
            raise FolderConflictError(
                f"{option} {str(folder)!r} already holds a run of this study "
                f"({_owner_text(old)}); pass --resume to continue it, or choose another "
                "folder")
        return FolderClaim(folder, old, True, removed, fd)
    except BaseException:
        _unlock(fd, folder / LOCK_NAME)
        raise


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux ``renameat2(RENAME_EXCHANGE)``); False if unsupported."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    return rc == 0


@contextlib.contextmanager
def staged_folder(folder: str | os.PathLike, *, command: str, identity: Mapping[str, Any],
                  seed: int | None = None, option: str = "--out",
                  replace: bool = False, replace_option: str = "--force"
                  ) -> Iterator[FolderClaim]:
    """Write a command's whole output into ``folder`` so that it never holds a mix.

    The same ownership rule as :func:`claim_folder` (one rule for every command that
    writes a folder); what differs is only what "the same study" means for a command that
    rewrites all of its files:

    * ``folder`` new, empty, or holding the same study of ``command`` (same inputs): written
      in place (same inputs give the same files; an interrupted rewrite leaves files of
      those same inputs only);
    * ``folder`` holding another study of ``command`` (e.g. another seed): refused
      (:class:`FolderConflictError`, naming the folder, what differs and the fix: another
      ``option`` or ``replace_option``); with ``replace=True`` the run writes into a fresh
      sibling ``.NAME.staging-PID`` and, on success, swaps it in atomically (the old content
      is removed); an interrupted run leaves ``folder`` untouched (the staging folder is
      removed at the next start);
    * anything else (another command's folder, unknown content, in use): refused.

    Yields the :class:`FolderClaim` of the folder to write into; the lock file is removed
    when the run ends.
    """
    folder = Path(folder)
    _make_folder(folder, option)
    parent = folder.resolve().parent
    for stale in parent.glob(f".{folder.name}.staging-*"):   # left by a killed run
        pid = stale.name.rsplit("-", 1)[-1]
        if not (pid.isdigit() and _pid_alive(int(pid))):
            shutil.rmtree(stale, ignore_errors=True)
    try:
        claim = claim_folder(folder, command=command, identity=identity, seed=seed,
                             option=option, allow_same=True)
    except FolderConflictError as exc:
        old = read_folder_manifest(folder)
        if old is None or old.get("command") != command or isinstance(exc, FolderInUseError):
            raise
        if not replace:
            ident = _canonical(dict(identity))
            what = "; ".join(_diff(old.get("identity"), ident)[:3]) or "identity"
            raise FolderConflictError(
                f"{option} {str(folder)!r} holds a finished run of {_owner_text(old)} with "
                f"other inputs ({what}); pass {replace_option} to replace it, or choose "
                f"another {option}") from None
        # another study of the same command: check it is not in use, then stage
        guard = _lock(folder, command, option)
        staging = parent / f".{folder.name}.staging-{os.getpid()}"
        shutil.rmtree(staging, ignore_errors=True)
        try:
            claim = claim_folder(staging, command=command, identity=identity, seed=seed,
                                 option=option)
            try:
                yield claim
            finally:
                claim.release()
            if not _exchange(staging, folder):
                backup = parent / f".{folder.name}.old-{os.getpid()}"
                os.rename(folder, backup)
                os.rename(staging, folder)
                staging = backup
            shutil.rmtree(staging, ignore_errors=True)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        finally:
            _unlock(guard, folder / LOCK_NAME)
        return
    with claim:
        yield claim


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
