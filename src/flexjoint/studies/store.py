"""Where a chunked study keeps its finished chunks (owned folder, verified chunk files).

A :class:`ChunkStore` lives in an owned folder (:func:`flexjoint._io.claim_folder`): the
folder's manifest records the study identity and its hash; each chunk file
``chunk-NNNNNN.npz`` (deterministic bytes: fixed zip timestamps, sorted members) carries
that hash in a member ``__study__``. On reuse a chunk is verified: a readable chunk of
another study (or one without a hash) is refused (:class:`~flexjoint._io.FolderConflictError`,
exit 2) instead of being mixed into the results; an unreadable one (truncated, garbage) is
recomputed. Only the process that owns the folder writes into it: with a distributed
executor the workers return arrays and the client writes them here.

:func:`write_parquet` writes a table (one row per run) with pyarrow (optional extra
``pip install "flexjoint[studies]"``).
"""

from __future__ import annotations

import io
import os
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

__all__ = ["ChunkStore", "npz_bytes", "load_npz", "write_parquet", "STUDY_MEMBER"]

STUDY_MEMBER = "__study__"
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

    def load(self, index: int) -> dict[str, np.ndarray] | None:
        """The arrays of chunk ``index`` (verified), or None if absent or unreadable.

        Raises :class:`FolderConflictError` for a readable chunk of another study.
        """
        p = self.path(index)
        try:
            arrays = load_npz(p)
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
        return arrays

    def save(self, index: int, arrays: Mapping[str, np.ndarray]) -> Path:
        """Write chunk ``index`` atomically, marked with the study hash."""
        data = dict(arrays)
        data[STUDY_MEMBER] = np.frombuffer(self.study_hash.encode("ascii"), dtype=np.uint8)
        return atomic_write_bytes(self.path(index), npz_bytes(data))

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
