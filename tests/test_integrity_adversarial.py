"""Adversarial cases of issue 23: nothing lost, nothing duplicated, nothing listening where it
shouldn't, every bad input one line (exit 2).

Each section pins one class of the issue; the cases are the ones an adversarial trial found
(replayed here, fast tier where possible). Network tests only ever connect to loopback
addresses (a plain TCP server of our own on 127.0.0.1).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from flexjoint import cli
from flexjoint._io import (
    LOCK_NAME,
    MANIFEST_NAME,
    FolderConflictError,
    claim_folder,
    read_folder_manifest,
    staged_folder,
)
from flexjoint.errors import InvalidParameterError

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _one_line_exit_2(argv, capsys, *needles):
    rc = cli.main(list(argv))
    err = capsys.readouterr().err
    assert rc == 2, (rc, err)
    assert len(err.strip().splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)
    return err


# ------------------------------------------------------------ 1. one folder-ownership rule
def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def test_staged_folder_refuses_other_inputs_unless_replace(tmp_path):
    out = tmp_path / "rep"
    with staged_folder(out, command="reproduce", identity={"seed": 2024}, seed=2024) as c:
        (c.path / "summary.json").write_text('{"seed": 2024}\n')
    before = _files(out)
    with pytest.raises(FolderConflictError) as info:
        with staged_folder(out, command="reproduce", identity={"seed": 5}, seed=5):
            pytest.fail("must not be entered")
    msg = str(info.value)
    assert str(out) in msg and "--force" in msg and "another --out" in msg and "seed" in msg
    assert _files(out) == before
    # the same inputs: rewritten in place (allowed, same files)
    with staged_folder(out, command="reproduce", identity={"seed": 2024}, seed=2024) as c:
        assert c.path == out and c.resumed
    # replace=True: swapped in at the end
    with staged_folder(out, command="reproduce", identity={"seed": 5}, seed=5,
                       replace=True) as c:
        (c.path / "summary.json").write_text('{"seed": 5}\n')
    assert json.loads((out / "summary.json").read_text()) == {"seed": 5}
    assert read_folder_manifest(out)["seed"] == 5
    assert not (out / LOCK_NAME).exists()


def test_no_lock_file_stays_after_success_or_refusal(tmp_path):
    out = tmp_path / "mc"
    with claim_folder(out, command="montecarlo", identity={"a": 1}) as claim:
        assert (out / LOCK_NAME).exists()
        with pytest.raises(FolderConflictError, match="in use"):   # still exclusive
            claim_folder(out, command="montecarlo", identity={"a": 1}, resume=True)
        assert claim.path == out
    assert not (out / LOCK_NAME).exists()
    with pytest.raises(FolderConflictError, match="differs"):
        claim_folder(out, command="montecarlo", identity={"a": 2}, resume=True)
    assert not (out / LOCK_NAME).exists()
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_NAME]


def test_lock_taken_on_a_removed_lock_file_is_retaken(tmp_path):
    """The race of removing lock files: a taker that locked the file its owner had just
    removed must notice it and lock the folder's current file instead."""
    import fcntl

    from flexjoint._io import _lock, _unlock

    folder = tmp_path / "f"
    folder.mkdir()
    stale = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT)   # opened before removal
    os.unlink(folder / LOCK_NAME)
    fcntl.flock(stale, fcntl.LOCK_EX | fcntl.LOCK_NB)     # what the racing taker would hold
    fd = _lock(folder, "montecarlo", "--out")             # not fooled: a new, held file
    assert (folder / LOCK_NAME).exists()
    assert os.fstat(fd).st_ino == os.stat(folder / LOCK_NAME).st_ino
    _unlock(fd, folder / LOCK_NAME)
    os.close(stale)
    assert not (folder / LOCK_NAME).exists()


def test_reproduce_cli_refuses_a_finished_run_of_other_inputs(tmp_path, capsys):
    """Issue 23 case 1 at the CLI edge: a folder holding a (finished) reproduction of seed
    2024 is refused for seed 5 (exit 2, one line naming the folder and --force)."""
    out = tmp_path / "r"
    with staged_folder(out, command="reproduce", seed=2024,
                       identity=_reproduce_identity(2024)) as c:
        (c.path / "summary.json").write_text('{"seed": 2024}\n')
    before = _files(out)
    _one_line_exit_2(["reproduce", "--quick", "--quiet", "--no-beyond", "--seed", "5",
                      "--out", str(out)], capsys, str(out), "--force", "another --out")
    assert _files(out) == before and not (out / LOCK_NAME).exists()


def _reproduce_identity(seed):
    from flexjoint.cli.reproduce import _canonical_identity

    return _canonical_identity(fmt="png", quick=True, seed=seed, link_length_m=None,
                               beyond=False, overrides={"method": "rk4-zoh", "seed": seed},
                               plant=None, compiled=True)


# ------------------------------------------------------------ 2. a chunk proves its rows
SWEEP = ["sweep", "--grid", "plant.K=100:140:6", "--set", "simulation.dt=2e-3",
         "--set", "simulation.duration=3.5", "--chunk-size", "2", "--quiet"]


@pytest.mark.slow
def test_copied_chunk_is_recomputed_no_row_duplicated_or_lost(tmp_path, capsys):
    pd = pytest.importorskip("pandas")
    out = tmp_path / "sw"
    assert cli.main([*SWEEP, "--out", str(out)]) == 0
    df = pd.read_parquet(out / "runs.parquet")
    summary = (out / "summary.json").read_bytes()
    assert list(df["run"]) == list(range(6))
    chunks = out / "chunks"
    shutil.copy(chunks / "chunk-000001.npz", chunks / "chunk-000000.npz")
    capsys.readouterr()
    assert cli.main([*SWEEP, "--out", str(out), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "chunk-000000.npz' holds rows [2, 4] instead of [0, 2]" in err, err
    again = pd.read_parquet(out / "runs.parquet")
    assert list(again["run"]) == list(range(6))
    assert again.equals(df)
    assert (out / "summary.json").read_bytes() == summary
    # an edited chunk (same rows, other numbers): its content hash no longer matches
    from flexjoint.studies.store import load_npz, npz_bytes

    a = load_npz(chunks / "chunk-000002.npz")
    a["run"] = a["run"] + 0      # same rows member; change a metric value
    key = next(k for k in a if a[k].dtype.kind == "f" and not k.startswith("__"))
    a[key] = a[key] * 2.0
    (chunks / "chunk-000002.npz").write_bytes(npz_bytes(a))
    assert cli.main([*SWEEP, "--out", str(out), "--resume"]) == 0
    assert "chunk-000002.npz' does not match its ledger entry" in capsys.readouterr().err
    assert pd.read_parquet(out / "runs.parquet").equals(df)


def test_chunk_without_ledger_entry_is_recomputed(tmp_path):
    from flexjoint.studies.runner import run_chunked

    def fn(chunk):
        return {"x": np.arange(chunk.start, chunk.stop, dtype=float)}

    out = tmp_path / "r"
    res = run_chunked(fn, 6, chunk_size=2, out_dir=out, seed=1)
    ledger = out / "ledger.jsonl"
    lines = ledger.read_text().splitlines()
    assert len(lines) == 3 and {json.loads(s)["chunk"] for s in lines} == {0, 1, 2}
    ledger.write_text("\n".join(lines[:2]) + "\n" + lines[2][:10])   # torn last line
    with pytest.warns(UserWarning, match="no entry in the chunk ledger"):
        again = run_chunked(fn, 6, chunk_size=2, out_dir=out, seed=1, resume=True)
    assert again.computed == (2,) and again.reused == (0, 1)
    np.testing.assert_array_equal(again.data["x"], res.data["x"])
    entries = [json.loads(s) for s in ledger.read_text().splitlines()[-1:]]
    assert entries[0]["chunk"] == 2                 # appended on a fresh line
    # and a third run reuses everything
    third = run_chunked(fn, 6, chunk_size=2, out_dir=out, seed=1, resume=True)
    assert third.computed == () and third.reused == (0, 1, 2)


def test_load_chunks_refuses_a_chunk_of_other_rows(tmp_path):
    from flexjoint.studies.runner import RunMismatchError, load_chunks, run_chunked

    out = tmp_path / "r"
    run_chunked(lambda c: {"x": np.arange(c.start, c.stop, dtype=float)}, 6, chunk_size=2,
                out_dir=out, seed=1)
    shutil.copy(out / "chunk-000002.npz", out / "chunk-000001.npz")
    with pytest.raises(RunMismatchError, match="does not hold rows"):
        load_chunks(out)


# ------------------------------------------------------------ 9. the two store checks
def test_chunk_with_no_study_hash_is_refused(tmp_path):
    """studies/store.py: a readable chunk without the study member is never reused."""
    from flexjoint.studies.store import ChunkStore, npz_bytes

    with ChunkStore.open(tmp_path / "s", command="montecarlo", identity={"a": 1}) as store:
        store.save(0, {"x": np.zeros(2)}, (0, 2))
        assert store.load(0, (0, 2)) is not None
        store.path(1).write_bytes(npz_bytes({"x": np.zeros(2)}))     # no __study__
        with pytest.raises(FolderConflictError, match="no known study"):
            store.load(1)
        with pytest.raises(FolderConflictError, match="no known study"):
            store.load(1, (2, 4))


def test_manifest_identity_edited_with_hash_kept_is_refused_on_resume(tmp_path, capsys):
    """_io.py: the manifest's recorded identity is compared, not only its stored hash."""
    mc = ["montecarlo", "--samples", "4", "--chunk-size", "2", "--controller", "fixed-time",
          "--dt", "2e-3", "--quiet", "--json"]
    out = tmp_path / "mc"
    assert cli.main([*mc, "--out", str(out)]) == 0
    capsys.readouterr()
    m = json.loads((out / MANIFEST_NAME).read_text())
    m["identity"]["seed"] = 999                      # edited; study_hash kept
    (out / MANIFEST_NAME).write_text(json.dumps(m))
    err = _one_line_exit_2([*mc, "--out", str(out), "--resume"], capsys, "differs")
    assert "seed" in err
