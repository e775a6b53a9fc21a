"""Resumable chunked runs: long studies that keep their finished work.

A run of ``n_samples`` samples is cut into chunks of ``chunk_size``. Chunk ``i`` gets
its own random generator derived **only** from ``(seed, i)``
(``numpy.random.SeedSequence(seed, spawn_key=(i,))``, the ``i``-th child of
``SeedSequence(seed).spawn``), so a chunk computes the same numbers whether it runs
in one go, after an interruption, or on another day. Each finished chunk is written
atomically (temporary file + rename) as ``chunk-000000.npz`` marked with the study hash
(:class:`flexjoint.studies.store.ChunkStore`); ``manifest.json`` records the run's identity
(command, sizes, seed, caller's ``meta``, version) and its hash, created exclusively in an
owned folder (:func:`flexjoint._io.claim_folder`: a lock names the running owner; another
run into the folder is refused). With ``resume=True``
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

Executors: ``executor=None`` computes the chunks in this process, one after the other.
Any :class:`concurrent.futures.Executor` spreads them (``ProcessPoolExecutor``, a Dask
``Client(...).get_executor()``, see :mod:`flexjoint.studies.executors`): the workers return
arrays, this process (the client) writes the store, streams the chunks to ``on_chunk`` in
chunk order and assembles the table, so the result is bit-identical whatever the executor
(the seeds come from ``(seed, chunk)`` only). ``fn`` must then be picklable (a module-level
function or callable object; Dask also takes closures).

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
draws which sample). Files: ``out_dir/manifest.json``, ``out_dir/chunk-NNNNNN.npz`` (each
with its row range; ``ledger.jsonl`` records range and content hash per chunk)
(deterministic bytes: fixed zip timestamps). :func:`load_chunks` assembles a finished
directory without recomputing anything.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint._io import MANIFEST_NAME, FolderConflictError, read_folder_manifest
from flexjoint.errors import (
    FlexjointError,
    InvalidParameterError,
    InvalidTypeError,
    check_int,
)
from flexjoint.studies.store import ChunkStore

__all__ = [
    "Chunk",
    "ChunkedRunResult",
    "RunMismatchError",
    "IncompleteRunError",
    "run_chunked",
    "load_chunks",
    "read_manifest",
    "chunk_seed_sequence",
    "tqdm_progress",
    "MANIFEST_NAME",
]

_FORMAT = "flexjoint-chunked-run/2"

#: ``out_dir`` holds a run of another configuration (or no ``resume``), is in use, or
#: belongs to another command (the owned-folder error of :mod:`flexjoint._io`)
RunMismatchError = FolderConflictError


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
        The assembled table (the ``keep`` columns), each of leading length ``n_samples``.
    n_samples, chunk_size, n_chunks, seed : int
        The run's shape and seed.
    computed, reused : tuple of int
        Chunk indices computed in this call and loaded from the store (resume).
    config_hash : str
        Hash of the run's identity (stored in the manifest and in every chunk).
    out_dir : pathlib.Path or None
    columns : tuple of str
        Every column the task returns (also those not kept in ``data``).
    """

    data: dict[str, np.ndarray]
    n_samples: int
    chunk_size: int
    n_chunks: int
    seed: int
    computed: tuple[int, ...]
    reused: tuple[int, ...]
    config_hash: str
    out_dir: Path | None
    columns: tuple[str, ...] = ()

    def to_dict(self, *, bookkeeping: bool = True) -> dict[str, Any]:
        """JSON-friendly summary (without the data arrays).

        ``bookkeeping=False`` leaves out what depends on how the run went (which chunks
        were reused, the folder), so that a resumed run's summary equals an uninterrupted
        one's.
        """
        d: dict[str, Any] = {
            "n_samples": self.n_samples, "chunk_size": self.chunk_size,
            "n_chunks": self.n_chunks, "seed": self.seed, "config_hash": self.config_hash,
            "columns": sorted(self.columns or self.data),
        }
        if bookkeeping:
            d.update(chunks_computed=list(self.computed), chunks_reused=list(self.reused),
                     out_dir=None if self.out_dir is None else str(self.out_dir))
        return d


def chunk_seed_sequence(seed: int, index: int) -> np.random.SeedSequence:
    """``SeedSequence(seed, spawn_key=(index,))`` = ``SeedSequence(seed).spawn(n)[index]``."""
    return np.random.SeedSequence(seed, spawn_key=(index,))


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


def compute_chunk(fn: Callable, seed: int, index: int, start: int, stop: int
                  ) -> dict[str, np.ndarray]:
    """Compute one chunk (what an executor's worker runs): generator from (seed, index)."""
    ss = chunk_seed_sequence(seed, index)
    chunk = Chunk(index=index, start=start, stop=stop, seed_sequence=ss,
                  rng=np.random.Generator(np.random.PCG64(ss)))
    return _normalise(fn(chunk), chunk)


def read_manifest(out_dir: str | os.PathLike) -> dict[str, Any]:
    """The ``manifest.json`` of a run directory (raises if absent or unreadable)."""
    path = Path(out_dir) / MANIFEST_NAME
    try:
        manifest = read_folder_manifest(out_dir)
    except FolderConflictError as exc:
        raise InvalidParameterError(
            f"{str(path)!r} is not a {_FORMAT} manifest ({exc}); choose another directory"
        ) from None
    if manifest is None:
        raise InvalidParameterError(
            f"{str(path)!r} not found: {str(out_dir)!r} is not a flexjoint run directory"
        )
    if manifest.get("identity", {}).get("format") != _FORMAT:
        raise InvalidParameterError(
            f"{str(path)!r} is not a {_FORMAT} manifest; choose another directory"
        )
    return manifest


def _identity(n_samples: int, chunk_size: int, seed: int, meta: Any) -> dict[str, Any]:
    from flexjoint._version import __version__

    return {"format": _FORMAT, "n_samples": n_samples, "chunk_size": chunk_size, "seed": seed,
            "meta": meta, "version": __version__,
            "seed_scheme": "SeedSequence(seed, spawn_key=(chunk,))"}


def _diff(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """The differing fields only, by dotted path (``meta.config.spread: 0.2 -> 0.1``)."""
    from flexjoint.config import config_diff

    return config_diff(old, new)


def tqdm_progress(total: int, *, desc: str = "samples", enabled: bool = True,
                  unit: str = "sample") -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback drawing a tqdm bar on stderr (terminal only).

    Call it with ``done == total`` to close the bar (the runner does).
    """
    import sys

    if not (enabled and sys.stderr.isatty()):
        return lambda done, total: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr,
               dynamic_ncols=True, leave=True)

    def update(done: int, total_: int) -> None:
        bar.update(done - bar.n)
        if done >= total_:
            bar.close()

    return update


def _in_flight_limit(executor: cf.Executor, max_in_flight: int | None) -> int:
    if max_in_flight is not None:
        return check_int("max_in_flight", max_in_flight, minimum=1)
    workers = getattr(executor, "_max_workers", None) or getattr(executor, "n_workers", None)
    return max(4, 2 * int(workers)) if workers else 16


def run_chunked(
    fn: Callable[[Chunk], Mapping[str, Any] | np.ndarray],
    n_samples: int,
    *,
    chunk_size: int,
    seed: int | None,
    store: ChunkStore | None = None,
    executor: cf.Executor | None = None,
    out_dir: str | os.PathLike | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    meta: Any = None,
    on_chunk: Callable[[int, dict[str, np.ndarray]], None] | None = None,
    keep: Iterable[str] | None = None,
    command: str = "run_chunked",
    max_in_flight: int | None = None,
) -> ChunkedRunResult:
    """Compute ``n_samples`` samples chunk by chunk, keeping every finished chunk.

    Parameters
    ----------
    fn : callable
        ``fn(chunk: Chunk) -> {name: array}`` (leading length ``chunk.size``); see the
        module docstring for its rules (picklable with a process/Dask executor).
    n_samples : int
        Total number of samples, >= 1.
    chunk_size : int
        Samples per chunk, >= 1 (the last chunk may be shorter). With an executor a chunk
        is one task: make it ~1 s of work or more (per-task overhead ~ms).
    seed : int >= 0 or None
        Root seed. ``None`` draws fresh OS entropy and records it in the manifest
        (on ``resume``, ``None`` adopts the recorded seed).
    store : ChunkStore, optional
        Where finished chunks are kept (an owned folder you opened with
        :meth:`ChunkStore.open` with this run's identity, see :func:`run_identity`).
    executor : concurrent.futures.Executor, optional
        Where chunks are computed (default: in this process, serially).
    out_dir : path, optional
        Shortcut: claim this folder (command ``command``) and keep the chunks there; it
        must be new or empty unless ``resume``. Mutually exclusive with ``store``.
    resume : bool
        Continue the run in ``out_dir``: chunks already written are loaded (verified), not
        recomputed. Refused (:data:`RunMismatchError`) if the manifest's configuration
        differs. On an empty directory it simply starts the run.
    progress : callable, optional
        ``progress(samples_done, n_samples)``, called once at the start (samples already
        stored) and after each chunk (:func:`tqdm_progress` makes a bar).
    meta : JSON-serialisable, optional
        Everything else that determines the results (e.g. the resolved config); stored in
        the manifest and part of its hash.
    on_chunk : callable, optional
        ``on_chunk(index, arrays)`` for every chunk **in chunk order** (streaming
        reduction; memory stays bounded by the chunk size).
    keep : iterable of str, optional
        Columns assembled in ``result.data`` (default all; ``()`` keeps none, for runs
        that only stream).
    command : str
        Owner recorded with ``out_dir``.
    max_in_flight : int, optional
        Chunks submitted to the executor at once (default 2 × its workers, at least 4).

    Returns
    -------
    ChunkedRunResult

    Raises
    ------
    InvalidParameterError, InvalidTypeError
        Bad arguments, or ``fn`` returned malformed columns.
    RunMismatchError
        ``out_dir`` holds a different run, a run and ``resume`` is False, a chunk of
        another study, or is in use by another process.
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
    if on_chunk is not None and not callable(on_chunk):
        raise InvalidTypeError(f"on_chunk must be callable or None, got {on_chunk!r}")
    if executor is not None and not isinstance(executor, cf.Executor):
        raise InvalidTypeError(
            f"executor must be a concurrent.futures.Executor or None, got "
            f"{type(executor).__name__}")
    if store is not None and out_dir is not None:
        raise InvalidParameterError("give either store or out_dir, not both")
    if store is not None and not isinstance(store, ChunkStore):
        raise InvalidTypeError(f"store must be a ChunkStore or None, got {type(store).__name__}")
    try:
        json.dumps(meta, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InvalidTypeError(f"run_chunked: meta must be JSON-serialisable: {exc}") from None
    keep_set = None if keep is None else set(keep)

    own_store = False
    if out_dir is not None:
        out = Path(out_dir)
        if seed is None and resume:
            try:
                seed = read_manifest(out)["identity"]["seed"]
            except InvalidParameterError:
                pass
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)
        store = ChunkStore.open(out, command=command,
                                identity=_identity(n_samples, chunk_size, seed, meta),
                                seed=seed, resume=resume)
        own_store = True
    elif seed is None:
        if store is not None:
            raise InvalidParameterError("seed=None needs out_dir (the seed is recorded there)")
        seed = int(np.random.SeedSequence().entropy)
    try:
        return _run(fn, n_samples, chunk_size, seed, store, executor, progress, on_chunk,
                    keep_set, max_in_flight, meta)
    finally:
        if own_store:
            store.close()


def run_identity(n_samples: int, chunk_size: int, seed: int, meta: Any) -> dict[str, Any]:
    """The identity :func:`run_chunked` records (for :meth:`ChunkStore.open`)."""
    return _identity(n_samples, chunk_size, seed, meta)


def _run(fn, n_samples, chunk_size, seed, store, executor, progress, on_chunk, keep_set,
         max_in_flight, meta) -> ChunkedRunResult:
    n_chunks = -(-n_samples // chunk_size)

    def bounds(i: int) -> tuple[int, int]:
        return i * chunk_size, min(n_samples, (i + 1) * chunk_size)

    loaded: dict[int, dict[str, np.ndarray]] = {}
    existing = store.existing(n_chunks) if store is not None else set()
    for i in sorted(existing):
        a = store.load(i, bounds(i))        # verified (raises for another study's chunk;
        # None for a chunk that cannot prove it holds rows bounds(i): recomputed)
        if a is not None and all(v.shape[:1] == (bounds(i)[1] - bounds(i)[0],)
                                 for v in a.values()):
            loaded[i] = a
    reused = tuple(sorted(loaded))
    todo = [i for i in range(n_chunks) if i not in loaded]
    done = sum(bounds(i)[1] - bounds(i)[0] for i in loaded)
    if progress is not None:
        progress(done, n_samples)

    columns: dict[str, tuple[np.dtype, tuple[int, ...]]] | None = None
    kept: dict[int, dict[str, np.ndarray]] = {}
    pending: dict[int, dict[str, np.ndarray]] = {}
    next_out = 0
    all_columns: tuple[str, ...] = ()

    def accept(i: int, arrays: dict[str, np.ndarray]) -> None:
        nonlocal columns, next_out, all_columns
        sig = {k: (a.dtype, a.shape[1:]) for k, a in arrays.items()}
        if columns is None:
            columns = sig
            all_columns = tuple(sorted(sig))
        elif sig != columns:
            raise InvalidParameterError(
                f"run_chunked: chunk {i} has columns {sorted(sig)} with dtypes/shapes "
                f"{sig} but earlier chunks had {columns}; fn must return the same columns "
                f"every time"
            )
        pending[i] = arrays
        while next_out in pending:          # stream in chunk order
            a = pending.pop(next_out)
            if on_chunk is not None:
                on_chunk(next_out, a)
            kept[next_out] = (a if keep_set is None
                              else {k: v for k, v in a.items() if k in keep_set})
            next_out += 1

    def finished(i: int, arrays: dict[str, np.ndarray]) -> None:
        nonlocal done
        if store is not None:
            store.save(i, arrays, bounds(i))
        done += bounds(i)[1] - bounds(i)[0]
        if progress is not None:
            progress(done, n_samples)

    computed: list[int] = []
    todo_set = set(todo)
    if executor is None:
        for i in range(n_chunks):
            if i in todo_set:
                arrays = compute_chunk(fn, seed, i, *bounds(i))
                accept(i, arrays)            # validate before it is stored
                finished(i, arrays)
                computed.append(i)
            else:
                accept(i, loaded.pop(i))
    else:
        for i in reused:
            accept(i, loaded.pop(i))
        limit = _in_flight_limit(executor, max_in_flight)
        queue = list(todo)
        futures: dict[cf.Future, int] = {}
        retries: dict[int, int] = {}
        try:
            while queue or futures:
                while queue and len(futures) < limit:
                    i = queue.pop(0)
                    futures[executor.submit(compute_chunk, fn, seed, i, *bounds(i))] = i
                finished_now, _ = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED)
                for fut in sorted(finished_now, key=lambda f: futures[f]):
                    i = futures.pop(fut)
                    try:
                        arrays = fut.result()
                    except (FlexjointError, KeyboardInterrupt):
                        raise                   # the chunk's own error: not the executor's
                    except Exception:
                        # the executor lost the chunk (a killed worker; distributed's
                        # concurrent.futures bridge can then fail with a ValueError of its
                        # own): a chunk depends on (seed, index) only, so computing it again
                        # gives the same numbers
                        retries[i] = retries.get(i, 0) + 1
                        if retries[i] > _MAX_CHUNK_RETRIES:
                            raise
                        queue.insert(0, i)
                        continue
                    accept(i, arrays)
                    finished(i, arrays)
                    computed.append(i)
        finally:
            for fut in futures:
                fut.cancel()
    if next_out != n_chunks:  # pragma: no cover - every chunk is accepted above
        raise RuntimeError(f"run_chunked: only {next_out} of {n_chunks} chunks assembled")
    if kept and kept[0]:
        data = {k: np.concatenate([kept[i][k] for i in range(n_chunks)], axis=0)
                for k in kept[0]}
    else:
        data = {}
    return ChunkedRunResult(
        data=data, n_samples=n_samples, chunk_size=chunk_size, n_chunks=n_chunks,
        seed=int(seed), computed=tuple(sorted(computed)), reused=reused,
        config_hash=store.study_hash if store is not None else _hash(
            _identity(n_samples, chunk_size, seed, meta)),
        out_dir=None if store is None else store.claim.path, columns=all_columns,
    )


#: times a chunk lost by the executor (not failed by its own computation) is submitted again
_MAX_CHUNK_RETRIES = 3


def _hash(identity: Mapping[str, Any]) -> str:
    """The study hash of ``identity`` (as :func:`flexjoint._io.claim_folder` computes it)."""
    from flexjoint._io import _canonical, identity_hash

    return identity_hash(_canonical(dict(identity)))


def load_chunks(out_dir: str | os.PathLike, *, subdir: str = "") -> dict[str, np.ndarray]:
    """Assemble the table of a finished run directory (no recomputation, no lock).

    Raises :class:`IncompleteRunError` naming the missing chunks if the run was
    interrupted (continue it with ``run_chunked(..., resume=True)``).
    """
    from flexjoint.studies.store import ROWS_MEMBER, STUDY_MEMBER, load_npz

    out = Path(out_dir)
    manifest = read_manifest(out)
    ident = manifest["identity"]
    n_chunks = -(-int(ident["n_samples"]) // int(ident["chunk_size"]))
    cdir = out / subdir if subdir else out
    paths = [cdir / f"chunk-{i:06d}.npz" for i in range(n_chunks)]
    missing = [i for i, p in enumerate(paths) if not p.exists()]
    if missing:
        shown = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
        raise IncompleteRunError(
            f"run {str(out)!r} is incomplete: {len(missing)} of {n_chunks} chunks missing "
            f"({shown}); continue it with --resume (run_chunked(..., resume=True))"
        )
    parts = []
    for p in paths:
        a = load_npz(p)
        mark = a.pop(STUDY_MEMBER, None)
        if mark is None or bytes(mark.astype(np.uint8)).decode("ascii", "replace") != \
                manifest["study_hash"]:
            raise RunMismatchError(
                f"chunk file {str(p)!r} does not belong to the study of {str(out)!r}; the "
                "folder mixes two studies")
        i = len(parts)
        want = [i * int(ident["chunk_size"]),
                min(int(ident["n_samples"]), (i + 1) * int(ident["chunk_size"]))]
        rows = a.pop(ROWS_MEMBER, None)
        if rows is None or [int(v) for v in np.asarray(rows).ravel()[:2]] != want:
            raise RunMismatchError(
                f"chunk file {str(p)!r} does not hold rows {want} (copied or renamed?); "
                "continue the run with --resume to recompute it")
        parts.append(a)
    return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
