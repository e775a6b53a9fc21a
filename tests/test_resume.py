"""Resumable chunked runs: a run killed mid-way and resumed equals an uninterrupted run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexjoint import InvalidParameterError, InvalidTypeError
from flexjoint.studies.runner import (
    MANIFEST_NAME,
    IncompleteRunError,
    RunMismatchError,
    chunk_seed_sequence,
    load_chunks,
    read_manifest,
    run_chunked,
)

# A study that uses the library: K drawn around the paper's 120 N·m/rad, residual of the HOTP.
SCRIPT = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from flexjoint import hotp_residual
    from flexjoint.studies.runner import run_chunked

    out_dir, resume, delay = sys.argv[1], sys.argv[2] == "resume", float(sys.argv[3])

    def study(chunk):
        time.sleep(delay)
        K = 120.0 * (1.0 + 0.1 * chunk.rng.uniform(-1.0, 1.0, chunk.size))
        eps6 = chunk.rng.uniform(0.0, 1.0, chunk.size)
        amp = hotp_residual(eps6, 2.928, np.sqrt(K / 8.0))
        return {"K": K, "eps6": eps6, "amplitude": amp,
                "sample": np.arange(chunk.start, chunk.stop)}

    res = run_chunked(study, 37, chunk_size=5, out_dir=out_dir, seed=2024, resume=resume,
                      meta={"study": "hotp-K", "spread": 0.1})
    print(json.dumps(res.to_dict()))
    """
)


def _run(script: Path, out_dir: Path, mode: str, delay: float) -> dict:
    proc = subprocess.run([sys.executable, str(script), str(out_dir), mode, str(delay)],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)



def _kill_when_exists(proc, path, *, timeout_s, poll_s):
    """SIGKILL ``proc`` as soon as ``path`` (its first finished chunk) exists."""
    deadline = time.monotonic() + timeout_s
    try:
        while not path.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "first chunk never appeared"
            time.sleep(poll_s)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()

@pytest.mark.slow
def test_killed_run_resumes_to_bit_identical_table(tmp_path):
    script = tmp_path / "study.py"
    script.write_text(SCRIPT, encoding="utf-8")
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    n_chunks = 8  # ceil(37 / 5)

    proc = subprocess.Popen([sys.executable, str(script), str(killed), "fresh", "0.4"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _kill_when_exists(proc, killed / "chunk-000000.npz", timeout_s=90.0, poll_s=0.01)
    assert proc.returncode == -signal.SIGKILL
    on_disk = sorted(killed.glob("chunk-*.npz"))
    assert 1 <= len(on_disk) < n_chunks, "the run was not interrupted mid-way"
    with pytest.raises(IncompleteRunError, match="incomplete"):
        load_chunks(killed)
    before = {p.name: p.read_bytes() for p in on_disk}

    resumed = _run(script, killed, "resume", 0.0)
    assert resumed["chunks_reused"] == sorted(int(p.stem[-6:]) for p in on_disk)
    assert len(resumed["chunks_computed"]) == n_chunks - len(on_disk)
    uninterrupted = _run(script, clean, "fresh", 0.0)
    assert uninterrupted["chunks_reused"] == []
    assert resumed["config_hash"] == uninterrupted["config_hash"]

    a, b = load_chunks(killed), load_chunks(clean)
    assert sorted(a) == sorted(b) == ["K", "amplitude", "eps6", "sample"]
    for key in a:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape == (37,)
        assert a[key].tobytes() == b[key].tobytes(), key  # bit-identical
    np.testing.assert_array_equal(a["sample"], np.arange(37))
    # finished chunks were kept, not rewritten, and every chunk file is byte-identical
    for name, data in before.items():
        assert (killed / name).read_bytes() == data
    for p in sorted(clean.glob("chunk-*.npz")):
        assert (killed / p.name).read_bytes() == p.read_bytes()
    assert not list(killed.glob(".*.tmp"))


# ---------------------------------------------------------------- in-process behaviour
def _study(chunk):
    x = chunk.rng.normal(size=(chunk.size, 2))
    return {"x": x, "i": np.arange(chunk.start, chunk.stop)}


def test_interrupted_in_process_then_resumed(tmp_path):
    calls = []

    def flaky(chunk):
        calls.append(chunk.index)
        if chunk.index == 3 and len(calls) == 4:
            raise KeyboardInterrupt
        return _study(chunk)

    with pytest.raises(KeyboardInterrupt):
        run_chunked(flaky, 23, chunk_size=4, out_dir=tmp_path / "r", seed=7)
    res = run_chunked(flaky, 23, chunk_size=4, out_dir=tmp_path / "r", seed=7, resume=True)
    assert res.reused == (0, 1, 2) and res.computed == (3, 4, 5)
    ref = run_chunked(_study, 23, chunk_size=4, out_dir=tmp_path / "ref", seed=7)
    for k in ref.data:
        assert res.data[k].tobytes() == ref.data[k].tobytes()
    assert res.data["x"].shape == (23, 2)


def test_chunk_generators_follow_seed_sequence_spawn(tmp_path):
    res = run_chunked(_study, 10, chunk_size=3, out_dir=tmp_path, seed=11)
    children = np.random.SeedSequence(11).spawn(4)
    expected = np.concatenate([
        np.random.Generator(np.random.PCG64(c)).normal(size=(n, 2))
        for c, n in zip(children, (3, 3, 3, 1), strict=True)
    ])
    np.testing.assert_array_equal(res.data["x"], expected)
    assert chunk_seed_sequence(11, 2).generate_state(4).tolist() == \
        children[2].generate_state(4).tolist()


def test_different_seeds_differ_same_seed_repeats(tmp_path):
    a = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path / "a", seed=1).data["x"]
    b = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path / "b", seed=2).data["x"]
    c = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path / "c", seed=1).data["x"]
    assert not np.array_equal(a, b)
    assert a.tobytes() == c.tobytes()


def test_resume_refuses_changed_configuration(tmp_path):
    run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path, seed=1, meta={"spread": 0.1})
    with pytest.raises(RunMismatchError, match="already holds a run.*resume"):
        run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path, seed=1, meta={"spread": 0.1})
    for kw, what in [({"seed": 2}, "seed"), ({"chunk_size": 2}, "chunk_size"),
                     ({"meta": {"spread": 0.2}}, "meta"), ({"n_samples": 7}, "n_samples")]:
        args = {"n_samples": 6, "chunk_size": 3, "seed": 1, "meta": {"spread": 0.1}} | kw
        n = args.pop("n_samples")
        with pytest.raises(RunMismatchError, match=f"configuration differs.*{what}"):
            run_chunked(_study, n, out_dir=tmp_path, resume=True, **args)
    ok = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path, seed=1, meta={"spread": 0.1},
                     resume=True)
    assert ok.computed == () and ok.reused == (0, 1)


def test_seed_none_is_recorded_and_adopted_on_resume(tmp_path):
    first = run_chunked(_study, 4, chunk_size=2, out_dir=tmp_path, seed=None)
    assert read_manifest(tmp_path)["identity"]["seed"] == first.seed
    (tmp_path / "chunk-000001.npz").unlink()
    again = run_chunked(_study, 4, chunk_size=2, out_dir=tmp_path, seed=None, resume=True)
    assert again.computed == (1,)
    assert again.data["x"].tobytes() == first.data["x"].tobytes()


def test_progress_and_stale_temporary_files(tmp_path):
    run_chunked(_study, 5, chunk_size=2, out_dir=tmp_path, seed=3)
    (tmp_path / "chunk-000002.npz").unlink()
    (tmp_path / ".chunk-000002.npz.abc.tmp").write_bytes(b"half")
    seen = []
    run_chunked(_study, 5, chunk_size=2, out_dir=tmp_path, seed=3, resume=True,
                progress=lambda d, t: seen.append((d, t)))
    assert seen == [(4, 5), (5, 5)]
    assert not list(tmp_path.glob(".*.tmp"))
    manifest = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert "time" not in json.dumps(manifest).lower()


def test_resume_recomputes_an_unreadable_chunk(tmp_path):
    ref = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path, seed=5)
    (tmp_path / "chunk-000001.npz").write_bytes(b"garbage")
    res = run_chunked(_study, 6, chunk_size=3, out_dir=tmp_path, seed=5, resume=True)
    assert res.computed == (1,)
    assert res.data["x"].tobytes() == ref.data["x"].tobytes()


@pytest.mark.parametrize(
    ("fn", "kw", "exc", "pattern"),
    [
        (_study, {"n_samples": 0}, InvalidParameterError, "n_samples must be an integer >= 1"),
        (_study, {"chunk_size": 0}, InvalidParameterError, "chunk_size"),
        (_study, {"chunk_size": 2.5}, InvalidTypeError, "chunk_size"),
        (_study, {"seed": -1}, InvalidParameterError, "seed"),
        (_study, {"resume": "yes"}, InvalidTypeError, "resume"),
        (_study, {"meta": {"x": float("nan")}}, InvalidTypeError, "JSON"),
        (_study, {"progress": 3}, InvalidTypeError, "progress"),
        ("notfn", {}, InvalidTypeError, "callable"),
        (lambda c: np.zeros(c.size + 1), {}, InvalidParameterError, "leading length"),
        (lambda c: {"a b": np.zeros(c.size)}, {}, InvalidParameterError, "identifiers"),
        (lambda c: [1, 2], {}, InvalidTypeError, "mapping"),
        (lambda c: {"a": np.zeros(c.size) if c.index == 0 else np.zeros(c.size, int)}, {},
         InvalidParameterError, "same columns"),
    ],
)
def test_bad_arguments(tmp_path, fn, kw, exc, pattern):
    args = {"n_samples": 4, "chunk_size": 2, "seed": 0, "out_dir": tmp_path / "r"} | kw
    n = args.pop("n_samples")
    with pytest.raises(exc, match=pattern):
        run_chunked(fn, n, **args)


def test_load_chunks_errors(tmp_path):
    with pytest.raises(InvalidParameterError, match="not a flexjoint run directory"):
        load_chunks(tmp_path)
    (tmp_path / MANIFEST_NAME).write_text("{}")
    with pytest.raises(InvalidParameterError, match="manifest"):
        load_chunks(tmp_path)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InvalidParameterError, match="not a directory"):
        run_chunked(_study, 2, chunk_size=1, out_dir=f, seed=0)
    with pytest.raises(InvalidParameterError, match="cannot be created"):
        run_chunked(_study, 2, chunk_size=1, out_dir=f / "chunks", seed=0)


# ---------------------------------------------------------------- the real CLI
@pytest.mark.slow
def test_montecarlo_cli_killed_and_resumed(tmp_path, capsys):
    """``flexjoint montecarlo --out DIR`` killed mid-way, then ``--resume``: same result."""
    import flexjoint.cli as cli

    args = ["montecarlo", "--samples", "24", "--chunk-size", "3", "--dt", "0.005",
            "--controller", "fixed-time", "--seed", "11", "--quiet"]
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", *args, "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _kill_when_exists(proc, killed / "chunks" / "chunk-000000.npz", timeout_s=120.0,
                      poll_s=0.002)
    n_done = len(list((killed / "chunks").glob("chunk-*.npz")))
    if n_done == 8:  # pragma: no cover - machine too fast to interrupt; still check resume
        pytest.skip("the run finished before it could be killed")
    assert 1 <= n_done < 8
    assert not (killed / "summary.json").exists()

    assert cli.main([*args, "--out", str(killed), "--resume"]) == 0
    assert cli.main([*args, "--out", str(clean)]) == 0
    capsys.readouterr()
    a = json.loads((killed / "summary.json").read_text())
    b = json.loads((clean / "summary.json").read_text())
    # issue 14: no bookkeeping in summary.json, so a resumed run's equals an uninterrupted
    # run's byte for byte (every number bit-identical: floats round-trip through JSON)
    assert a == b
    assert (killed / "summary.json").read_bytes() == (clean / "summary.json").read_bytes()
    assert not list(killed.rglob(".*.tmp"))
    for p in sorted((clean / "chunks").glob("chunk-*.npz")):
        assert (killed / "chunks" / p.name).read_bytes() == p.read_bytes(), p.name
    # resuming with another seed is refused with a one-line input error (exit 2)
    bad = [a if a != "11" else "12" for a in args]
    assert cli.main([*bad, "--out", str(killed), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "configuration differs" in err and "seed" in err and "Traceback" not in err


# ---------------------------------------------------------------- property: any interruption
@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(1, 20), st.integers(1, 6), st.integers(0, 2**31), st.data())
def test_any_interruption_point_resumes_identically(n, chunk, seed, data):
    """Interrupt after any chunk, lose any subset of finished chunks: same final table."""
    import tempfile

    n_chunks = -(-n // chunk)
    stop_after = data.draw(st.integers(0, n_chunks))
    lost = data.draw(st.sets(st.integers(0, max(0, stop_after - 1)), max_size=3))

    class Stop(Exception):
        pass

    def interrupted(c):
        if c.index >= stop_after:
            raise Stop
        return _study(c)

    with tempfile.TemporaryDirectory() as d:
        ref = run_chunked(_study, n, chunk_size=chunk, out_dir=Path(d) / "ref", seed=seed)
        run = Path(d) / "run"
        try:
            run_chunked(interrupted, n, chunk_size=chunk, out_dir=run, seed=seed)
        except Stop:
            pass
        for i in lost:
            (run / f"chunk-{i:06d}.npz").unlink(missing_ok=True)
        res = run_chunked(_study, n, chunk_size=chunk, out_dir=run, seed=seed, resume=True)
        assert sorted(res.computed + res.reused) == list(range(n_chunks))
        for k in ref.data:
            assert res.data[k].tobytes() == ref.data[k].tobytes()
        assert load_chunks(run)["x"].tobytes() == ref.data["x"].tobytes()


def test_written_files_get_ordinary_permissions(tmp_path):
    mask = os.umask(0)
    os.umask(mask)
    run_chunked(_study, 2, chunk_size=1, out_dir=tmp_path, seed=0)
    for p in [tmp_path / MANIFEST_NAME, *tmp_path.glob("chunk-*.npz")]:
        assert p.stat().st_mode & 0o777 == 0o666 & ~mask, p.name


def test_montecarlo_cli_never_overwrites_a_run(tmp_path, capsys):
    import flexjoint.cli as cli

    args = ["montecarlo", "--samples", "2", "--chunk-size", "1", "--dt", "0.01",
            "--controller", "fixed-time", "--quiet", "--out", str(tmp_path / "mc")]
    assert cli.main(args) == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "mc" / "chunks").iterdir()}
    capsys.readouterr()
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--resume" in err and len(err.splitlines()) == 1
    after = {p.name: p.read_bytes() for p in (tmp_path / "mc" / "chunks").iterdir()}
    assert before == after
