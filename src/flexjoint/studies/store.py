"""Where a chunked study keeps its finished chunks (owned folder, verified chunk files).

A :class:`ChunkStore` lives in an owned folder (:func:`flexjoint._io.claim_folder`): the
folder's manifest records the study identity and its hash; each chunk file
``chunk-NNNNNN.npz`` (deterministic bytes: fixed zip timestamps, sorted members) carries
that hash in a member ``__study__``. On reuse a chunk is verified: a readable chunk of
another study (or one without a hash) is refused (:class:`~flexjoint._io.FolderConflictError`,
exit 2) instead of being mixed into the results; an unreadable one (truncated, garbage) is
recomputed. Only the process that owns the folder writes into it: with a distributed
executor the workers return arrays and the client writes them here.

A chunk also proves which runs it holds: it carries its row range ``[start, stop)`` in a
member ``__rows__``, and the folder's chunk ledger ``ledger.jsonl`` (next to the chunks,
the manifest's record of them: one appended line per written chunk, ``{"chunk", "rows",
"sha256"}`` of the file's bytes) records both when the chunk is written. A chunk whose
range or content hash does not match the ledger (a file copied over another, renamed, edited,
or written before its ledger line by a killed run) is recomputed with a warning, never
reused: no row is duplicated or lost.

:func:`write_parquet` writes a table (one row per run) with pyarrow (optional extra
``pip install "flexjoint[studies]"``).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import warnings
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint._io import (
    FolderClaim,
    FolderConflictError,
    atomic_write_bytes,
    claim_folder,
)

__all__ = ["ChunkStore", "npz_bytes", "load_npz", "write_parquet", "STUDY_MEMBER",
           "ROWS_MEMBER", "LEDGER_NAME"]

STUDY_MEMBER = "__study__"
ROWS_MEMBER = "__rows__"
LEDGER_NAME = "ledger.jsonl"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """An ``.npz`` archive with fixed member timestamps (byte-identical for equal data)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(arrays[name]),
                                      allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All members of an ``.npz`` file (no pickles)."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


class ChunkStore:
    """Chunk files of one study in an owned folder.

    Parameters
    ----------
    claim : FolderClaim
        The owned folder (its ``study_hash`` marks every chunk).
    subdir : str
        Subfolder of the chunk files ("" = the folder itself).
    own_claim : bool
        Release the claim in :meth:`close`.
    """

    def __init__(self, claim: FolderClaim, subdir: str = "", *, own_claim: bool = False):
        self.claim = claim
        self.dir = claim.path / subdir if subdir else claim.path
        self.dir.mkdir(parents=True, exist_ok=True)
        self._own = own_claim
        self._ledger: dict[int, dict[str, Any]] | None = None
        #: ``(index, reason)`` of the chunks found on disk but not reused (recomputed)
        self.rejected: list[tuple[int, str]] = []

    @classmethod
    def open(cls, folder: str | os.PathLike, *, command: str, identity: Mapping[str, Any],
             seed: int | None = None, resume: bool = False, subdir: str = "",
             option: str = "out_dir") -> ChunkStore:
        """Claim ``folder`` (see :func:`flexjoint._io.claim_folder`) and open its store."""
        claim = claim_folder(folder, command=command, identity=identity, seed=seed,
                             resume=resume, option=option)
        try:
            return cls(claim, subdir, own_claim=True)
        except BaseException:
            claim.release()
            raise

    @property
    def study_hash(self) -> str:
        return self.claim.study_hash

    @property
    def manifest(self) -> dict[str, Any]:
        return self.claim.manifest

    def path(self, index: int) -> Path:
        return self.dir / f"chunk-{index:06d}.npz"

    def existing(self, n_chunks: int) -> set[int]:
        """Indices ``< n_chunks`` with a chunk file on disk."""
        return {i for i in range(n_chunks) if self.path(i).exists()}

    @property
    def ledger_path(self) -> Path:
        return self.dir / LEDGER_NAME

    def ledger(self) -> dict[int, dict[str, Any]]:
        """The chunk ledger: index -> ``{"rows": [start, stop], "sha256": hex}`` (last line
        of an index wins; a torn last line of a killed run is ignored)."""
        if self._ledger is None:
            entries: dict[int, dict[str, Any]] = {}
            try:
                text = self.ledger_path.read_text(encoding="utf-8")
            except FileNotFoundError:
                text = ""
            self._torn = bool(text) and not text.endswith("\n")
            for line in text.splitlines():
                try:
                    e = json.loads(line)
                    entries[int(e["chunk"])] = {"rows": [int(r) for r in e["rows"]],
                                                "sha256": str(e["sha256"])}
                except (ValueError, KeyError, TypeError):
                    continue
            self._ledger = entries
        return self._ledger

    def _reject(self, index: int, reason: str) -> None:
        self.rejected.append((index, reason))
        warnings.warn(f"chunk file {str(self.path(index))!r} {reason}: recomputed",
                      stacklevel=3)

    def load(self, index: int, rows: tuple[int, int] | None = None
             ) -> dict[str, np.ndarray] | None:
        """The arrays of chunk ``index`` (verified), or None if absent or unreadable.

        Raises :class:`FolderConflictError` for a readable chunk of another study (or of no
        known study). With ``rows = (start, stop)``, the chunk must also prove that it holds
        exactly those rows: its ``__rows__`` member and the ledger's range and content hash
        must match, else it is not reused (None, with a warning; see :attr:`rejected`).
        """
        p = self.path(index)
        try:
            data = p.read_bytes()
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except FileNotFoundError:
            return None
        except (OSError, ValueError, zipfile.BadZipFile, EOFError):
            return None          # truncated or garbage (not one of our atomic writes): redo
        mark = arrays.pop(STUDY_MEMBER, None)
        got = None if mark is None else bytes(mark.astype(np.uint8)).decode("ascii", "replace")
        if got != self.study_hash:
            raise FolderConflictError(
                f"chunk file {str(p)!r} belongs to "
                + ("no known study (it has no study hash)" if got is None
                   else f"another study ({got[:12]} != {self.study_hash[:12]})")
                + "; the folder would mix two studies: remove the file or choose another "
                  "folder")
        held = arrays.pop(ROWS_MEMBER, None)
        if rows is None:
            return arrays
        want = [int(rows[0]), int(rows[1])]
        held = None if held is None else [int(v) for v in np.asarray(held).ravel()[:2]]
        entry = self.ledger().get(index)
        if held != want:
            self._reject(index, f"holds rows {held} instead of {want} (copied or renamed?)")
            return None
        if entry is None:
            self._reject(index, "has no entry in the chunk ledger (written by an interrupted "
                                "run?)")
            return None
        if entry["rows"] != want or entry["sha256"] != hashlib.sha256(data).hexdigest():
            self._reject(index, "does not match its ledger entry (rows or content hash "
                                "differ: edited or replaced?)")
            return None
        return arrays

    def save(self, index: int, arrays: Mapping[str, np.ndarray],
             rows: tuple[int, int] | None = None) -> Path:
        """Write chunk ``index`` atomically, marked with the study hash; with ``rows``
        (its ``[start, stop)``) also its range, then append its ledger line."""
        data = dict(arrays)
        data[STUDY_MEMBER] = np.frombuffer(self.study_hash.encode("ascii"), dtype=np.uint8)
        if rows is not None:
            data[ROWS_MEMBER] = np.asarray([int(rows[0]), int(rows[1])], dtype=np.int64)
        blob = npz_bytes(data)
        path = atomic_write_bytes(self.path(index), blob)
        if rows is not None:
            entry = {"chunk": int(index), "rows": [int(rows[0]), int(rows[1])],
                     "sha256": hashlib.sha256(blob).hexdigest()}
            self.ledger()
            line = ("\n" if self._torn else "") + json.dumps(entry, sort_keys=True) + "\n"
            self._torn = False
            fd = os.open(self.ledger_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            try:
                os.write(fd, line.encode("ascii"))
                os.fsync(fd)
            finally:
                os.close(fd)
            self.ledger()[int(index)] = {"rows": entry["rows"], "sha256": entry["sha256"]}
        return path

    def load_all(self, n_chunks: int, columns: Iterable[str] | None = None
                 ) -> dict[str, np.ndarray]:
        """Concatenate chunks ``0..n_chunks-1`` (only ``columns`` if given)."""
        parts = []
        for i in range(n_chunks):
            a = self.load(i)
            if a is None:
                raise FolderConflictError(f"chunk {i} of {str(self.dir)!r} is missing")
            parts.append(a if columns is None else {k: a[k] for k in columns})
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def close(self) -> None:
        if self._own:
            self.claim.release()

    def __enter__(self) -> ChunkStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_parquet(path: str | os.PathLike, columns: Mapping[str, np.ndarray], *,
                  metadata: Mapping[str, str] | None = None) -> Path:
    """Write ``columns`` (equal-length 1-D arrays; 2-D become list columns) to Parquet.

    Atomic (temporary file + rename); pandas-readable (``pandas.read_parquet``).
    Needs pyarrow: ``pip install "flexjoint[studies]"``.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - exercised without the extra
        from flexjoint.errors import FlexjointError

        raise FlexjointError(
            'writing Parquet tables needs pyarrow: pip install "flexjoint[studies]"') from None
    arrays = {}
    for name, col in columns.items():
        col = np.asarray(col)
        arrays[name] = pa.array(list(col)) if col.ndim > 1 else pa.array(col)
    table = pa.table(arrays)
    if metadata:
        table = table.replace_schema_metadata({str(k): str(v) for k, v in metadata.items()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return atomic_write_bytes(path, sink.getvalue().to_pybytes())
