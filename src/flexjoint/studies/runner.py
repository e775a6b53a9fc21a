"""Resumable chunked runs: long studies that keep their finished work.

A run of ``n_samples`` samples is cut into chunks of ``chunk_size``. Chunk ``i`` gets
its own random generator derived **only** from ``(seed, i)``
(``numpy.random.SeedSequence(seed, spawn_key=(i,))``, the ``i``-th child of
``SeedSequence(seed).spawn``), so a chunk computes the same numbers whether it runs
in one go, after an interruption, or on another day. Each finished chunk is written
atomically (temporary file + rename) as ``chunk-000000.npz``; ``manifest.json`` records
the run's identity (sizes, seed, caller's ``meta``) and its hash. With ``resume=True``
an interrupted run skips the chunks already on disk and computes only the rest; the
assembled table is bit-identical to an uninterrupted run. Resuming with a different
configuration is refused (:class:`RunMismatchError`) instead of mixing two studies.

Usage (this is what ``flexjoint montecarlo --resume`` is meant to build on)::

    from flexjoint.studies.runner import run_chunked

    def one_chunk(chunk):                       # chunk: flexjoint.studies.runner.Chunk
        k = 120.0 * (1 + 0.1 * chunk.rng.uniform(-1, 1, chunk.size))
        return {"K_Nm_per_rad": k, "amplitude_rad": some_vectorised_study(k)}

    res = run_chunked(one_chunk, 1000, chunk_size=100, out_dir="runs/mc", seed=2024,
                      resume=args.resume, meta={"config": resolved_cfg},
                      progress=lambda done, total: ...)
    res.data["amplitude_rad"]                   # shape (1000,), same on every resume

Rules for ``fn``:

* take one :class:`Chunk` (``index``, ``start``, ``stop``, ``size``, ``rng``,
  ``seed_sequence``) and return a mapping ``name -> array`` whose arrays all have
  leading length ``chunk.size`` (or a single array, stored as ``"values"``);
* draw randomness **only** from ``chunk.rng`` (or ``chunk.seed_sequence``), never from
  a global generator; do not put wall-clock times in the returned arrays;
* be a pure function of the chunk and the ``meta`` configuration: everything that
  changes the results must be in ``meta`` (it is hashed), otherwise a resume cannot
  detect a changed study.

``chunk_size`` is part of the run's identity (changing it changes which generator
draws which sample). Files: ``out_dir/manifest.json``, ``out_dir/chunk-NNNNNN.npz``
(deterministic bytes: fixed zip timestamps). :func:`load_chunks` assembles a finished
directory without recomputing anything.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint._io import atomic_write_bytes, atomic_write_json
from flexjoint.config import config_hash
from flexjoint.errors import (
    InvalidParameterError,
    InvalidTypeError,
    check_int,
)

__all__ = [
    "Chunk",
    "ChunkedRunResult",
    "RunMismatchError",
    "IncompleteRunError",
    "run_chunked",
    "load_chunks",
    "read_manifest",
    "chunk_seed_sequence",
    "MANIFEST_NAME",
]

MANIFEST_NAME = "manifest.json"
_FORMAT = "flexjoint-chunked-run/1"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class RunMismatchError(InvalidParameterError):
    """``out_dir`` holds a run with a different configuration (or no ``resume``)."""


class IncompleteRunError(InvalidParameterError):
    """:func:`load_chunks` found missing chunks (the run was interrupted)."""


@dataclass(frozen=True)
class Chunk:
    """The inputs of one chunk: which samples, and the generator reserved for them.

    Attributes
    ----------
    index : int
        Chunk number, 0-based.
    start, stop : int
        Global sample range ``[start, stop)``.
    seed_sequence : numpy.random.SeedSequence
        ``SeedSequence(seed, spawn_key=(index,))``; spawn from it for sub-streams.
    rng : numpy.random.Generator
        ``Generator(PCG64(seed_sequence))``, fresh for every call.
    """

    index: int
    start: int
    stop: int
    seed_sequence: np.random.SeedSequence
    rng: np.random.Generator = field(repr=False)

    @property
    def size(self) -> int:
        """Number of samples in this chunk (``stop - start``)."""
        return self.stop - self.start


@dataclass(frozen=True)
class ChunkedRunResult:
    """Outcome of :func:`run_chunked`.

    Attributes
    ----------
    data : dict of str to ndarray
        The assembled table, each array of leading length ``n_samples``.
    n_samples, chunk_size, n_chunks, seed : int
        The run's shape and seed.
    computed, reused : tuple of int
        Chunk indices computed in this call and loaded from disk (resume).
    config_hash : str
        Hash stored in the manifest.
    out_dir : pathlib.Path
    """

    data: dict[str, np.ndarray]
    n_samples: int
    chunk_size: int
    n_chunks: int
    seed: int
    computed: tuple[int, ...]
    reused: tuple[int, ...]
    config_hash: str
    out_dir: Path

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (without the data arrays)."""
        return {
            "n_samples": self.n_samples, "chunk_size": self.chunk_size,
            "n_chunks": self.n_chunks, "seed": self.seed,
            "chunks_computed": list(self.computed), "chunks_reused": list(self.reused),
            "config_hash": self.config_hash, "out_dir": str(self.out_dir),
            "columns": sorted(self.data),
        }


def chunk_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """``SeedSequence(seed, spawn_key=(index,))`` = ``SeedSequence(seed).spawn(n)[index]``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


def _chunk_path(out_dir: Path, index: int) -> Path:
    return out_dir / f"chunk-{index:06d}.npz"


def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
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


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _normalise(out: Any, chunk: Chunk) -> dict[str, np.ndarray]:
    if isinstance(out, np.ndarray):
        out = {"values": out}
    if not isinstance(out, Mapping) or not out:
        raise InvalidTypeError(
            f"run_chunked: fn must return a non-empty mapping name -> array (or one array), "
            f"got {type(out).__name__} for chunk {chunk.index}"
        )
    arrays: dict[str, np.ndarray] = {}
    for name, value in out.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise InvalidParameterError(
                f"run_chunked: column names must be identifiers, got {name!r}"
            )
        arr = np.asarray(value)
        if arr.dtype == object:
            raise InvalidTypeError(f"run_chunked: column {name!r} is not numeric (dtype object)")
        if arr.ndim == 0 or arr.shape[0] != chunk.size:
            raise InvalidParameterError(
                f"run_chunked: column {name!r} of chunk {chunk.index} must have leading length "
                f"{chunk.size} (one row per sample), got shape {arr.shape}"
            )
        arrays[name] = arr
    return arrays


def read_manifest(out_dir: str | os.PathLike) -> dict[str, Any]:
    """The ``manifest.json`` of a run directory (raises if absent or unreadable)."""
    path = Path(out_dir) / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidParameterError(
            f"{str(path)!r} not found: {str(out_dir)!r} is not a flexjoint run directory"
        ) from None
    except (OSError, ValueError) as exc:
        raise InvalidParameterError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != _FORMAT:
        raise InvalidParameterError(
            f"{str(path)!r} is not a {_FORMAT} manifest; choose another directory"
        )
    return manifest


def _identity(n_samples: int, chunk_size: int, seed: int, meta: Any) -> dict[str, Any]:
    return {"n_samples": n_samples, "chunk_size": chunk_size, "seed": seed, "meta": meta}


def _diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """The differing fields only, by dotted path (``meta.config.spread: 0.2 -> 0.1``)."""
    from flexjoint.config import config_diff

    return config_diff(old, new)


def run_chunked(
    fn: Callable[[Chunk], Mapping[str, Any] | np.ndarray],
    n_samples: int,
    *,
    chunk_size: int,
    out_dir: str | os.PathLike,
    seed: int | None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    meta: Any = None,
) -> ChunkedRunResult:
    """Compute ``n_samples`` samples chunk by chunk, keeping every finished chunk on disk.

    Parameters
    ----------
    fn : callable
        ``fn(chunk: Chunk) -> {name: array}`` (leading length ``chunk.size``); see the
        module docstring for its rules.
    n_samples : int
        Total number of samples, >= 1.
    chunk_size : int
        Samples per chunk file, >= 1 (the last chunk may be shorter).
    out_dir : path
        Run directory (created). Must not already hold a run unless ``resume``.
    seed : int >= 0 or None
        Root seed. ``None`` draws fresh OS entropy and records it in the manifest
        (on ``resume``, ``None`` adopts the recorded seed).
    resume : bool
        Continue the run in ``out_dir``: chunks already written are loaded, not
        recomputed. Refused (:class:`RunMismatchError`) if the manifest's
        configuration differs. On an empty directory it simply starts the run.
    progress : callable, optional
        ``progress(samples_done, n_samples)``, called after each chunk (and once at
        the start with the samples already on disk).
    meta : JSON-serialisable, optional
        Everything else that determines the results (e.g. the resolved config);
        stored in the manifest and part of its hash.

    Returns
    -------
    ChunkedRunResult

    Raises
    ------
    InvalidParameterError, InvalidTypeError
        Bad arguments, or ``fn`` returned malformed columns.
    RunMismatchError
        ``out_dir`` holds a different run, or a run and ``resume`` is False.
    """
    if not callable(fn):
        raise InvalidTypeError(f"run_chunked: fn must be callable, got {type(fn).__name__}")
    n_samples = check_int("n_samples", n_samples, minimum=1)
    chunk_size = check_int("chunk_size", chunk_size, minimum=1)
    if seed is not None:
        seed = check_int("seed", seed, minimum=0)
    if not isinstance(resume, bool):
        raise InvalidTypeError(f"resume must be True or False, got {resume!r}")
    if progress is not None and not callable(progress):
        raise InvalidTypeError(f"progress must be callable or None, got {progress!r}")
    try:
        json.dumps(meta, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InvalidTypeError(f"run_chunked: meta must be JSON-serialisable: {exc}") from None

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(f"out_dir {str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a file, permission denied, read-only file system
        raise InvalidParameterError(
            f"out_dir {str(out)!r} cannot be created ({exc.strerror or exc}); choose a "
            f"writable directory path"
        ) from None
    manifest_path = out / MANIFEST_NAME
    if manifest_path.exists():
        old = read_manifest(out)
        if not resume:
            raise RunMismatchError(
                f"{str(out)!r} already holds a run ({old.get('n_chunks')} chunks); pass "
                f"resume=True (--resume) to continue it, or choose an empty directory"
            )
        if seed is None:
            seed = old["identity"]["seed"]
        ident = _identity(n_samples, chunk_size, seed, meta)
        ident = json.loads(json.dumps(ident, sort_keys=True))  # tuples -> lists, as stored
        if config_hash(ident) != old.get("config_hash") or ident != old.get("identity"):
            raise RunMismatchError(
                f"cannot resume {str(out)!r}: its configuration differs ("
                f"{_diff(old.get('identity', {}), ident)}); rerun with the original settings "
                f"or choose another directory"
            )
    else:
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)
        ident = json.loads(json.dumps(_identity(n_samples, chunk_size, seed, meta),
                                      sort_keys=True))
        n_chunks = -(-n_samples // chunk_size)
        atomic_write_json(manifest_path, {
            "format": _FORMAT, "identity": ident, "config_hash": config_hash(ident),
            "n_chunks": n_chunks, "seed_scheme": "SeedSequence(seed, spawn_key=(chunk,))",
        })
    digest = config_hash(ident)
    n_chunks = -(-n_samples // chunk_size)
    for stale in out.glob(".chunk-*.tmp"):  # left by a kill during a write
        stale.unlink(missing_ok=True)

    parts: list[dict[str, np.ndarray]] = []
    computed: list[int] = []
    reused: list[int] = []
    columns: dict[str, tuple[np.dtype, tuple[int, ...]]] | None = None
    existing = {i for i in range(n_chunks) if _chunk_path(out, i).exists()}
    done = sum(min(chunk_size, n_samples - i * chunk_size) for i in existing)
    if progress is not None:
        progress(done, n_samples)
    for i in range(n_chunks):
        start, stop = i * chunk_size, min(n_samples, (i + 1) * chunk_size)
        path = _chunk_path(out, i)
        arrays = None
        if i in existing:
            try:
                arrays = _load_npz(path)
            except (OSError, ValueError, zipfile.BadZipFile):
                arrays = None  # unreadable (should not happen with atomic writes): recompute
            if arrays is not None and any(a.shape[:1] != (stop - start,) for a in
                                          arrays.values()):
                arrays = None
        if arrays is not None:
            reused.append(i)
        else:
            ss = chunk_seed_sequence(seed, i)
            chunk = Chunk(index=i, start=start, stop=stop, seed_sequence=ss,
                          rng=np.random.Generator(np.random.PCG64(ss)))
            arrays = _normalise(fn(chunk), chunk)
            atomic_write_bytes(path, _npz_bytes(arrays))
            computed.append(i)
            if i not in existing:
                done += stop - start
        sig = {k: (a.dtype, a.shape[1:]) for k, a in arrays.items()}
        if columns is None:
            columns = sig
        elif sig != columns:
            raise InvalidParameterError(
                f"run_chunked: chunk {i} has columns {sorted(sig)} with dtypes/shapes "
                f"{sig} but earlier chunks had {columns}; fn must return the same columns "
                f"every time"
            )
        parts.append(arrays)
        if progress is not None and computed and computed[-1] == i:
            progress(done, n_samples)
    data = {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
    return ChunkedRunResult(
        data=data, n_samples=n_samples, chunk_size=chunk_size, n_chunks=n_chunks,
        seed=int(seed), computed=tuple(computed), reused=tuple(reused), config_hash=digest,
        out_dir=out,
    )


def load_chunks(out_dir: str | os.PathLike) -> dict[str, np.ndarray]:
    """Assemble the table of a finished run directory (no recomputation).

    Raises :class:`IncompleteRunError` naming the missing chunks if the run was
    interrupted (continue it with ``run_chunked(..., resume=True)``).
    """
    out = Path(out_dir)
    manifest = read_manifest(out)
    n_chunks = int(manifest["n_chunks"])
    missing = [i for i in range(n_chunks) if not _chunk_path(out, i).exists()]
    if missing:
        shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
        raise IncompleteRunError(
            f"run {str(out)!r} is incomplete: {len(missing)} of {n_chunks} chunks missing "
            f"({shown}); continue it with --resume (run_chunked(..., resume=True))"
        )
    parts = [_load_npz(_chunk_path(out, i)) for i in range(n_chunks)]
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
