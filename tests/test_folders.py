"""Owned output folders (issue 14, the five data-integrity cases), with real processes.

1. two runs into one folder at once: one wins, the other is refused naming the owner;
2. chunks without a manifest (or of another study) are never reused;
3. one command never overwrites another command's folder;
4. ``reproduce`` over another seed's folder: a killed run leaves the old folder intact,
   a finished one replaces it whole (never a mix);
5. after SIGKILL: stale temporaries are cleaned, the dead owner's lock is taken over, and
   the resumed summary.json equals an uninterrupted run's byte for byte.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import flexjoint.cli as cli
from flexjoint._io import (
    LOCK_NAME,
    FolderConflictError,
    claim_folder,
    read_folder_manifest,
    refuse_foreign_folder,
    staged_folder,
)
from flexjoint.studies.runner import load_chunks

MC = ["montecarlo", "--samples", "24", "--chunk-size", "3", "--dt", "0.005",
      "--controller", "fixed-time", "--quiet"]


def _flexjoint(*argv, **kw):
    return subprocess.Popen([sys.executable, "-m", "flexjoint", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _finish(proc, timeout=240):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _kill_when(proc, cond, *, timeout_s=180.0, poll_s=0.005):
    deadline = time.monotonic() + timeout_s
    try:
        while not cond():
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, "never reached the kill point"
            time.sleep(poll_s)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.communicate()


# ---------------------------------------------------------------- 1. concurrent runs
@pytest.mark.slow
def test_two_runs_started_together_one_is_refused(tmp_path):
    out = tmp_path / "mc"
    procs = {seed: _flexjoint(*MC, "--seed", str(seed), "--out", str(out)) for seed in (0, 1)}
    results = {seed: _finish(p) for seed, p in procs.items()}
    codes = sorted(rc for rc, _, _ in results.values())
    assert codes == [0, 2], {s: r[2] for s, r in results.items()}
    winner = next(s for s, r in results.items() if r[0] == 0)
    loser_err = next(r[2] for r in results.values() if r[0] == 2)
    assert len(loser_err.strip().splitlines()) == 1, loser_err
    # the holder is named by its pid, or, when the loser looks in the instant between the
    # claim and the pid being written, as "a process that is starting" (both say who holds it)
    assert ("in use by a running study (pid" in loser_err
            or "in use by a running study (a process that is starting)" in loser_err
            or "configuration differs" in loser_err), loser_err
    assert "flexjoint montecarlo" in loser_err
    manifest = read_folder_manifest(out)
    assert manifest["seed"] == winner and manifest["identity"]["seed"] == winner
    load_chunks(out, subdir="chunks")                 # every chunk is the winner's study
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == winner
    # a later resume with the loser's seed is refused; with the winner's it is a no-op
    loser = 1 - winner
    assert cli.main([*MC, "--seed", str(loser), "--out", str(out), "--resume"]) == 2
    assert cli.main([*MC, "--seed", str(winner), "--out", str(tmp_path / "clean")]) == 0
    assert (tmp_path / "clean" / "summary.json").read_bytes() == \
        (out / "summary.json").read_bytes()


HOLDER = textwrap.dedent("""
    import sys, time
    from flexjoint._io import claim_folder
    claim = claim_folder(sys.argv[1], command="montecarlo", identity={"study": "held"})
    print("ready", flush=True)
    time.sleep(120)
""")


@pytest.mark.slow
def test_a_live_owner_is_named_and_its_folder_refused(tmp_path, capsys):
    out = tmp_path / "held"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        assert cli.main([*MC, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"in use by a running study (pid {holder.pid}" in err
        assert "'flexjoint montecarlo'" in err and len(err.strip().splitlines()) == 1
        assert cli.main(["sweep", "--grid", "K=100,120", "--out", str(out)]) == 2
        assert f"pid {holder.pid}" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
    # the owner died: its lock is free, but the folder still holds its (other) study
    assert cli.main([*MC, "--out", str(out)]) == 2
    assert "configuration differs" in capsys.readouterr().err


# ---------------------------------------------------------------- 2. chunks need identity
@pytest.mark.slow
def test_chunks_without_manifest_or_of_another_study_are_never_reused(tmp_path, capsys):
    seed1 = tmp_path / "seed1"
    assert cli.main([*MC, "--seed", "1", "--out", str(seed1)]) == 0
    copy = tmp_path / "copy"
    shutil.copytree(seed1, copy)
    (copy / "manifest.json").unlink()
    (copy / "summary.json").unlink()
    capsys.readouterr()
    for extra in ([], ["--resume"]):
        assert cli.main([*MC, "--seed", "0", "--out", str(copy), *extra]) == 2
        err = capsys.readouterr().err
        assert "holds no flexjoint manifest" in err, err
    assert not (copy / "summary.json").exists()
    # a chunk file of the seed-1 study planted into an interrupted seed-0 run
    seed0 = tmp_path / "seed0"
    assert cli.main([*MC, "--seed", "0", "--out", str(seed0)]) == 0
    (seed0 / "summary.json").unlink()
    shutil.copy(seed1 / "chunks" / "chunk-000002.npz", seed0 / "chunks" / "chunk-000002.npz")
    capsys.readouterr()
    assert cli.main([*MC, "--seed", "0", "--out", str(seed0), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "chunk-000002.npz" in err and "belongs to another study" in err
    assert not (seed0 / "summary.json").exists()


# ---------------------------------------------------------------- 3. commands keep apart
@pytest.mark.slow
def test_one_command_never_writes_into_another_commands_folder(tmp_path, capsys):
    rep = tmp_path / "rep"
    with claim_folder(rep, command="reproduce", identity={"seed": 2024}, seed=2024):
        pass
    (rep / "summary.json").write_text('{"seed": 2024}\n')
    before = {p.name: p.read_bytes() for p in rep.iterdir()}
    proc = _flexjoint(*MC, "--out", str(rep))
    rc, _, err = _finish(proc)
    assert rc == 2 and "belongs to 'flexjoint reproduce' (seed 2024)" in err, err
    assert {p.name: p.read_bytes() for p in rep.iterdir()} == before
    mc = tmp_path / "mc"
    assert cli.main([*MC, "--out", str(mc)]) == 0
    snapshot = {p.name: p.read_bytes() for p in mc.iterdir() if p.is_file()}
    capsys.readouterr()
    for argv in (["sweep", "--grid", "K=100,120", "--out", str(mc)],
                 ["reproduce", "--quick", "--quiet", "--no-beyond", "--out", str(mc)]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert "belongs to 'flexjoint montecarlo'" in err and len(err.splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in mc.iterdir() if p.is_file()} == snapshot
    # the helper other commands (track --plot, compare --out) call before writing
    with pytest.raises(FolderConflictError, match="belongs to 'flexjoint montecarlo'"):
        refuse_foreign_folder(mc, "track", option="--plot")
    refuse_foreign_folder(mc, "montecarlo")
    refuse_foreign_folder(tmp_path, "track")           # not an owned folder: fine


# ---------------------------------------------------------------- 4. reproduce swap
STAGER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from flexjoint._io import staged_folder
    seed = int(sys.argv[2])
    with staged_folder(sys.argv[1], command="reproduce", identity={"seed": seed},
                       seed=seed, replace=True) as claim:
        for i in range(6):
            (claim.path / f"fig{i}.txt").write_text(f"seed {seed}\\n")
            print("wrote", i, flush=True)
            time.sleep(float(sys.argv[3]))
        (claim.path / "summary.json").write_text(f'{{"seed": {seed}}}\\n')
""")


def _stage(folder, seed, delay):
    return subprocess.Popen([sys.executable, "-c", STAGER, str(folder), str(seed), str(delay)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()
            if p.is_file() and p.name != LOCK_NAME}


@pytest.mark.slow
def test_staged_folder_killed_leaves_old_run_finished_replaces_it(tmp_path):
    out = tmp_path / "repro"
    assert _finish(_stage(out, 2024, 0.0))[0] == 0
    old = _files(out)
    assert json.loads(old["summary.json"]) == {"seed": 2024}
    proc = _stage(out, 5, 0.5)
    assert proc.stdout.readline().startswith("wrote 0")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    proc.stderr.close()
    assert _files(out) == old                             # untouched: no mix of seeds
    assert list(tmp_path.glob(".repro.staging-*"))        # the killed run's work
    rc, _, err = _finish(_stage(out, 5, 0.0))
    assert rc == 0, err
    new = _files(out)
    assert json.loads(new["summary.json"]) == {"seed": 5}
    assert all(v == b"seed 5\n" for k, v in new.items() if k.startswith("fig"))
    assert read_folder_manifest(out)["seed"] == 5
    assert not list(tmp_path.glob(".repro.*"))            # staging and old copies removed


@pytest.mark.slow
def test_reproduce_over_another_seed_never_mixes(tmp_path):
    """The real command: seed 2024, the same inputs again, seed 5 without --force (refused),
    an interrupted seed 5, then a finished seed 5. Also issue 23 case 1 and issue 24's 0-byte
    lock (formerly a test of its own in test_integrity_adversarial.py, which ran the same
    reproductions again): a finished run leaves no lock file; the same inputs again rewrite
    the same files (summary.json identical); other inputs are refused with one line naming
    --force and the folder; --force replaces them."""
    out = tmp_path / "r"
    args = ["reproduce", "--quick", "--quiet", "--no-beyond", "--out", str(out)]
    rc, _, err = _finish(_flexjoint(*args, "--seed", "2024", cwd=tmp_path))
    assert rc == 0, err
    assert not (out / LOCK_NAME).exists()
    old = _files(out)
    summary = (out / "summary.json").read_bytes()
    rc, _, err = _finish(_flexjoint(*args, "--seed", "2024", cwd=tmp_path))   # same inputs
    assert rc == 0, err
    assert (out / "summary.json").read_bytes() == summary and not (out / LOCK_NAME).exists()
    old = _files(out)
    rc, _, err = _finish(_flexjoint(*args, "--seed", "5", cwd=tmp_path))      # other inputs
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "--force" in err and str(out) in err
    assert _files(out) == old
    proc = _flexjoint(*args, "--seed", "5", "--force", cwd=tmp_path)
    _kill_when(proc, lambda: any(p.suffix == ".png" for s in tmp_path.glob(".r.staging-*")
                                 for p in s.iterdir()))
    assert _files(out) == old
    assert read_folder_manifest(out)["seed"] == 2024
    rc, _, err = _finish(_flexjoint(*args, "--seed", "5", "--force", cwd=tmp_path))
    assert rc == 0, err
    assert read_folder_manifest(out)["seed"] == 5
    assert json.loads((out / "summary.json").read_text())["config"]["seed"] == 5
    assert not (out / LOCK_NAME).exists()
    assert not list(tmp_path.glob(".r.*"))


# ---------------------------------------------------------------- 5. kill, clean, resume
@pytest.mark.slow
def test_killed_run_stale_files_cleaned_lock_taken_over_summary_identical(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = _flexjoint(*MC, "--out", str(killed))
    _kill_when(proc, lambda: (killed / "chunks" / "chunk-000001.npz").exists())
    n_done = len(list((killed / "chunks").glob("chunk-*.npz")))
    if n_done == 8:  # pragma: no cover - machine too fast to interrupt
        pytest.skip("the run finished before it could be killed")
    lock = json.loads((killed / LOCK_NAME).read_text())
    assert lock["pid"] == proc.pid                      # a dead owner's lock is left behind
    # what a kill during atomic writes leaves (issue 14 case 5)
    for stale in (killed / ".manifest.json.k1.tmp", killed / ".summary.json.k2.tmp",
                  killed / "chunks" / ".chunk-000007.npz.k3.tmp"):
        stale.write_bytes(b"partial")
    rc, _, err = _finish(_flexjoint(*MC, "--out", str(killed), "--resume"))
    assert rc == 0, err
    assert not list(killed.rglob("*.tmp"))
    assert _finish(_flexjoint(*MC, "--out", str(clean)))[0] == 0
    assert (killed / "summary.json").read_bytes() == (clean / "summary.json").read_bytes()
    for p in sorted((clean / "chunks").glob("chunk-*.npz")):
        assert (killed / "chunks" / p.name).read_bytes() == p.read_bytes(), p.name
    assert not (killed / LOCK_NAME).exists()             # released and removed at the end


def test_staged_folder_refuses_unknown_content(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FolderConflictError, match="holds no flexjoint manifest"):
        with staged_folder(tmp_path, command="reproduce", identity={"seed": 1}):
            pass
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_track_and_compare_do_not_overwrite_a_study_folders_config(tmp_path, capsys):
    """Issue 14 case 3: ``track --plot DIR/x.png`` into a Monte Carlo folder is exit 2 and
    the study's resolved_config.toml is untouched."""
    from flexjoint.cli import main

    mc = tmp_path / "mc"
    assert main(["montecarlo", "--samples", "4", "--chunk-size", "2", "--controller",
                 "fixed-time", "--out", str(mc), "--quiet", "--json"]) == 0
    before = (mc / "resolved_config.toml").read_bytes()
    capsys.readouterr()
    code = main(["track", "--duration", "3.5", "--plot", str(mc / "x.png")])
    err = capsys.readouterr().err
    assert code == 2 and "belongs to 'flexjoint montecarlo'" in err and err.count("\n") == 1
    assert (mc / "resolved_config.toml").read_bytes() == before
    assert not (mc / "x.png").exists()                  # refused before the run
    assert main(["compare", "--out", str(mc), "--json"]) == 2
    assert (mc / "resolved_config.toml").read_bytes() == before
