"""Adversarial cases of issue 23: nothing lost, nothing duplicated, nothing listening where it
shouldn't, every bad input one line (exit 2).

Each section pins one class of the issue; the cases are the ones an adversarial trial found
(replayed here, fast tier where possible). Network tests only ever connect to loopback
addresses (a plain TCP server of our own on 127.0.0.1).
"""

from __future__ import annotations

import contextlib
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

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _one_line_exit_2(argv, capsys, *needles):
    try:
        rc = cli.main(list(argv))
    except SystemExit as exc:          # an argparse error (read before anything runs)
        rc = exc.code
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
SWEEP = ["sweep", "--grid", "K=100:140:6", "--set", "dt=2e-3",
         "--set", "duration=3.5", "--chunk-size", "2", "--quiet"]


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


# ------------------------------------------------------------ 3. nothing listens beyond loopback
def _listening(port: int) -> set[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of the LISTEN sockets on ``port``."""
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            addr, hexport = cols[1].rsplit(":", 1)
            if int(hexport, 16) == port and cols[3] == "0A":
                found.add(addr)
    return found


_LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000"}


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_local_dask_cluster_and_dashboard_listen_on_loopback_only():
    pytest.importorskip("dask.distributed")
    from urllib.parse import urlparse

    from flexjoint.studies.executors import open_executor

    with open_executor("dask", workers=1) as info:
        assert info.address.startswith("tcp://127.0.0.1:"), info.address
        link = urlparse(info.client.dashboard_link)
        assert link.hostname == "127.0.0.1", info.client.dashboard_link
        for port in (link.port, int(info.address.rsplit(":", 1)[1])):
            where = _listening(port)
            assert where and where <= _LOOPBACK_HEX, (port, where)


def test_app_prints_where_it_listens_and_warns_off_loopback():
    from flexjoint._net import listen_address
    from flexjoint.cli.app import listening_lines

    every = listening_lines(listen_address("0.0.0.0"), 5123)
    assert every[0] == ("info", "serving on http://0.0.0.0:5123/ (every interface of this "
                                "machine; here: http://127.0.0.1:5123/) (Ctrl-C to stop)")
    assert every[1][0] == "warning" and "--host 0.0.0.0 is not a loopback address" in every[1][1]
    assert len(every) == 2
    local = listening_lines(listen_address("127.0.0.1"), 5123)
    assert local == [("info", "serving on http://127.0.0.1:5123/ (Ctrl-C to stop)")]
    assert listening_lines(listen_address("localhost"), 5123)[0][1].startswith(
        "serving on http://127.0.0.1:5123/")


@pytest.mark.parametrize(("host", "needle"), [
    ("nonexistent.invalid", "cannot be resolved"),
    ("", "needs an address"),
])
def test_app_bad_host_is_one_line_exit_2(host, needle, capsys):
    pytest.importorskip("panel")
    _one_line_exit_2(["app", "--host", host, "--no-browser"], capsys, "--host", needle)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp")
def test_app_on_every_interface_really_listens_there(tmp_path):
    pytest.importorskip("panel")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", "app", "--host", "0.0.0.0",
                             "--port", str(port), "--no-browser"], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert f"serving on http://0.0.0.0:{port}/" in line, line
        warning = proc.stderr.readline()
        assert "warning: --host 0.0.0.0 is not a loopback address" in warning
        deadline = time.monotonic() + 180
        while not _listening(port) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
        assert _listening(port) == {"00000000"}       # what was printed: every interface
    finally:
        proc.terminate()
        proc.communicate(timeout=60)


# ------------------------------------------------------------ 4. one estimator, before running
_SENS = [f"{0.5 + i * 1e-3:.3f}" for i in range(1000)]
_ARM = ["arm", "compare", "--goal", "30", "20", "--no-mujoco", "--no-open-loop"]


@pytest.mark.parametrize(("argv", "needles"), [
    (["arm", "track", "--goal", "30", "20", "--duration", "1e4"],
     ("too much memory", "--max-memory 2 GB", "--duration")),
    (["arm", "track", "--goal", "30", "20", "--duration", "1e6"], ("too long", "--max-steps")),
    (["arm", "track", "--goal", "30", "20", "--tf", "1e9"], ("must lie in", "--tf")),
    (["arm", "track", "--goal", "30", "20", "--duration", "1e308"], ("too long",)),
    ([*_ARM, "--dt", "1e-9"], ("too long", "--dt")),
    ([*_ARM, "--sensitivity", *_SENS], ("too long", "--sensitivity")),
    ([*_ARM, "--dt", "10"], ("--dt", "must lie in (0.0, 0.1] s")),   # the vocabulary range
    ([*_ARM, "--tf", "0.5", "--dt", "0.1"], ("--dt 0.1 s is too coarse",)),
    (["sweep", "--random", "dt=uniform:1e-9:2e-9"], ("exceeds --max-steps",)),
    (["sweep", "--random", "duration=uniform:4:1e9"], ("exceeds --max-memory",)),
    (["sweep", "--grid", "K=80,90", "--random", "dt=loguniform:1e-9:1e-3",
      "--samples", "2"], ("exceeds --max-steps",)),
    (["montecarlo", "--samples", "2", "--dt", "5e-324"], ("exceeds --max-steps",)),
])
def test_every_command_estimates_before_it_runs(argv, needles, capsys):
    _one_line_exit_2([*argv, *(["--quiet"] if argv[0] in ("sweep", "montecarlo") else [])],
                     capsys, *needles)


@pytest.mark.parametrize("workers", ["1000000", str(2**63), "10000"])
@pytest.mark.parametrize("command", [["montecarlo", "--samples", "2"],
                                     ["sweep", "--grid", "K=80,90"]])
def test_absurd_worker_counts_refused_before_a_cluster_starts(command, workers, capsys,
                                                              monkeypatch):
    dd = pytest.importorskip("dask.distributed")

    def boom(*a, **k):  # pragma: no cover - the point is that it is never reached
        raise AssertionError("a LocalCluster was started")

    monkeypatch.setattr(dd, "LocalCluster", boom)
    _one_line_exit_2([*command, "--executor", "dask", "--workers", workers, "--quiet"],
                     capsys, "refusing to start", "--workers", "worker processes")


# ------------------------------------------------------------ 5. one size parser
def _max_memory_actions():
    from flexjoint.cli import build_parser

    def walk(parser, prefix):
        for a in parser._actions:
            if "--max-memory" in a.option_strings:
                yield prefix, a
            if a.__class__.__name__ == "_SubParsersAction":
                for name, sub in a.choices.items():
                    yield from walk(sub, (*prefix, name))

    return list(walk(build_parser(), ()))


def test_every_max_memory_uses_the_one_parser():
    from flexjoint.cli._common import memory_size

    found = _max_memory_actions()
    names = {" ".join(p) for p, _ in found}
    assert {"track", "vibration", "montecarlo", "sweep", "arm track",
            "arm compare"} <= names, names
    for prefix, action in found:
        assert action.type is memory_size, prefix
        assert action.type("4GB") == 4 * 2**30
        assert action.type("512MB") == 512 * 2**20
        assert action.type("4096") == 4096 * 2**20           # a bare number is MB everywhere


def test_bare_max_memory_is_megabytes_in_studies_too(capsys):
    # before: montecarlo read 4096 as 4 KB and refused; the estimate is ~250 MB
    assert cli.main(["montecarlo", "--samples", "2", "--chunk-size", "2", "--controller",
                     "fixed-time", "--max-memory", "4096", "--quiet", "--json"]) == 0
    capsys.readouterr()
    _one_line_exit_2(["montecarlo", "--samples", "2", "--max-memory", "100", "--quiet"],
                     capsys, "--max-memory 100 MB")


@pytest.mark.parametrize("value", ["1e308TB", "9" * 400, "-5", "0", "4XB", "0.0000001B"])
@pytest.mark.parametrize("command", [["montecarlo", "--samples", "2"], ["track"],
                                     ["arm", "track", "--goal", "30", "20"]])
def test_bad_memory_sizes_are_one_line(command, value, capsys):
    err = _one_line_exit_2([*command, "--max-memory", value], capsys, "--max-memory",
                           "memory size")
    assert len(err) < 300


# ------------------------------------------------------------ 6. scheduler addresses
@pytest.mark.parametrize(("address", "needle"), [
    ("notanaddress", "has no port"),
    ("", "needs an address"),
    ("tcp://127.0.0.1", "has no port"),
    ("127.0.0.1:99999", "is not a TCP port"),
    ("tcp://127.0.0.1:0", "is not a TCP port"),
    ("http://127.0.0.1:8787", "dashboard"),
    ("inproc://192.168.1.1/123/1", "inproc://"),
    ("tls://127.0.0.1:8786", "tls://"),
    ("ucx://127.0.0.1:8786", "ucx://"),
    ("tcp://::1:8786", "brackets"),
    ("tcp://nonexistent.invalid:8786", "cannot be resolved"),
])
def test_scheduler_address_validated_before_connecting(address, needle, capsys):
    pytest.importorskip("dask.distributed")
    _one_line_exit_2(["montecarlo", "--samples", "2", "--executor", "dask", "--scheduler",
                      address, "--quiet"], capsys, "--scheduler", needle)


def test_scheduler_parser_accepts_the_usual_spellings():
    from flexjoint._net import parse_scheduler_address

    assert parse_scheduler_address("tcp://127.0.0.1:8786").url == "tcp://127.0.0.1:8786"
    assert parse_scheduler_address("127.0.0.1:8786").url == "tcp://127.0.0.1:8786"
    assert parse_scheduler_address("tcp://[::1]:8786").url == "tcp://[::1]:8786"
    assert parse_scheduler_address("TCP://localhost:1").port == 1


def _serve(payload: bytes | None):
    """A plain TCP server of our own on 127.0.0.1: answers ``payload`` (None: says nothing)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    stop = threading.Event()

    def answer(conn):
        with conn:
            if payload is not None:
                with contextlib.suppress(OSError):
                    conn.sendall(payload)
            stop.wait(3.0)

    def loop():
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            threading.Thread(target=answer, args=(conn,), daemon=True).start()

    threading.Thread(target=loop, daemon=True).start()
    return srv, stop


@pytest.mark.parametrize(("payload", "needle"), [
    (b"\xff" * 64, "does not speak the Dask protocol"),          # a 2^64-ish frame size
    (b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nhi", "does not speak the Dask protocol"),
    (None, "no Dask scheduler answered within 1 s"),
])
def test_a_peer_that_is_not_a_dask_scheduler_is_named(payload, needle, capsys):
    pytest.importorskip("dask.distributed")
    srv, stop = _serve(payload)
    try:
        port = srv.getsockname()[1]
        _one_line_exit_2(["montecarlo", "--samples", "2", "--executor", "dask", "--scheduler",
                          f"tcp://127.0.0.1:{port}", "--connect-timeout", "1", "--quiet"],
                         capsys, needle)
    finally:
        stop.set()
        srv.close()


def test_closed_port_is_refused_at_once(capsys):
    pytest.importorskip("dask.distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]                   # closed once the block ends
    _one_line_exit_2(["montecarlo", "--samples", "2", "--executor", "dask", "--scheduler",
                      f"tcp://127.0.0.1:{port}", "--quiet"], capsys, "connection refused")


@pytest.mark.parametrize("value", ["0", "-1", "nan", "1e9"])
def test_connect_timeout_is_checked(value, capsys):
    pytest.importorskip("dask.distributed")
    _one_line_exit_2(["montecarlo", "--samples", "2", "--executor", "dask", "--scheduler",
                      "tcp://127.0.0.1:8786", "--connect-timeout", value, "--quiet"], capsys,
                     "--connect-timeout")


# ------------------------------------------------------------ 7. Ctrl-C
def _interrupt_after(argv, ready, *, cwd, extra_s=1.0, timeout=240):
    proc = subprocess.Popen([sys.executable, "-m", "flexjoint", *argv], cwd=cwd, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    while not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(extra_s)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return proc.returncode, out, err


@pytest.mark.parametrize("extra_s", [0.5, 2.5])
def test_sigint_during_reproduce_exits_130_cleanly(tmp_path, extra_s):
    """Issue 23 case 7: Ctrl-C while the compiled kernels run (threads inside native code)
    ends with 130 and one line, never a 'Fatal Python error'; the folder keeps no lock and
    is accepted again by the same command (same inputs: rewritten)."""
    out = tmp_path / "r"
    rc, _, err = _interrupt_after(["reproduce", "--quick", "--quiet", "--no-beyond", "--out",
                                   str(out)], lambda: (out / MANIFEST_NAME).exists(),
                                  cwd=tmp_path, extra_s=extra_s)
    if rc == 0:  # pragma: no cover - machine too fast to interrupt
        pytest.skip("the run finished before it could be interrupted")
    assert rc == 130, (rc, err)
    assert "Fatal Python error" not in err and "Traceback" not in err, err
    assert err.strip().splitlines() == ["flexjoint reproduce: interrupted"], err
    assert not (out / LOCK_NAME).exists()
    assert read_folder_manifest(out)["command"] == "reproduce"
    assert not list(tmp_path.glob(".r.*"))


@pytest.mark.slow
def test_sigint_during_montecarlo_resumes_to_the_same_summary(tmp_path):
    mc = ["montecarlo", "--samples", "8", "--chunk-size", "1", "--controller", "fixed-time",
          "--quiet", "--json"]
    out, clean = tmp_path / "mc", tmp_path / "clean"
    rc, _, err = _interrupt_after([*mc, "--out", str(out)],
                                  lambda: (out / "chunks" / "chunk-000001.npz").exists(),
                                  cwd=tmp_path, extra_s=0.0)
    if rc == 0:  # pragma: no cover
        pytest.skip("the run finished before it could be interrupted")
    assert rc == 130 and "Fatal Python error" not in err, err
    assert not (out / LOCK_NAME).exists()
    env = _env()
    for folder, extra in ((out, ["--resume"]), (clean, [])):
        done = subprocess.run([sys.executable, "-m", "flexjoint", *mc, "--out", str(folder),
                               *extra], env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
    assert (out / "summary.json").read_bytes() == (clean / "summary.json").read_bytes()


# ------------------------------------------------------------ 8. exit 2, one line, the value
def _deep_toml(tmp_path):
    p = tmp_path / "deep.toml"
    p.write_text("[a]\nx = " + "[" * 3000 + "]" * 3000 + "\n")
    return str(p)


@pytest.mark.parametrize(("argv", "needles"), [
    (lambda tmp: ["vibration", "--config", _deep_toml(tmp)], ("deep.toml", "too deeply")),
    (lambda tmp: ["optimize", "--particles", str(2**40)], ("too long", "--particles")),
    (lambda tmp: ["optimize", "--particles", str(10**30)], ("--particles",)),
    (lambda tmp: ["track", "--plot", ""], ("--plot", "expected a file name")),
    (lambda tmp: ["track", "--save", ""], ("--save", "expected a file name")),
    (lambda tmp: ["track", "--animate", ""], ("--animate", "expected a file name")),
    (lambda tmp: ["track", "--plot", "/dev/null"], ("--plot", "'/dev/null'", ".png")),
    (lambda tmp: ["arm", "track", "--goal", "30", "20", "--plot", str(tmp / "x.txt")],
     ("--plot", "x.txt", ".png")),
    (lambda tmp: ["arm", "track", "--goal", "30", "20", "--save", str(tmp)],
     ("--save", ".npz")),
])
def test_bad_values_are_one_line_exit_2(argv, needles, tmp_path, capsys):
    _one_line_exit_2(argv(tmp_path), capsys, *needles)
    assert not (tmp_path / "x.txt").exists()


def test_animate_into_a_read_only_folder_is_one_line_before_the_run(tmp_path, capsys):
    if os.geteuid() == 0:       # root writes through file modes: use a read-only file system
        target = "/proc/flexjoint-run.gif"
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        target = str(ro / "run.gif")
    for argv in (["track", "--animate", target],
                 ["arm", "track", "--goal", "30", "20", "--animate", target]):
        _one_line_exit_2(argv, capsys, "--animate", "cannot write into")


@pytest.mark.parametrize(("line", "needle"), [
    ('seed = "x"', "seed must be an integer"),
    ("seed = 1.5", "seed must be an integer"),
    ("stiffness_band = [1]", "stiffness_band must be a list of two numbers"),
    ('payload_scale = "big"', "payload_scale must be a number > 0, got 'big'"),
    ("tf = -1", "tf must be a number > 0"),
    ('plan = [1, 2]', "must be a string"),
])
def test_arm_compare_config_values_of_the_wrong_type(line, needle, tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(line + "\n")
    _one_line_exit_2([*_ARM, "--config", str(cfg)], capsys, "c.toml", needle)


def test_sample_parameters_refuses_by_estimate():
    from flexjoint.studies.budget import BudgetExceededError
    from flexjoint.studies.sampling import sample_parameters

    with pytest.raises(BudgetExceededError, match=r"sample_parameters\(n=1e\+12\)"):
        sample_parameters(10**12)


def test_urdf_parser_output_does_not_spill(tmp_path, capfd):
    pytest.importorskip("pinocchio")
    urdf = tmp_path / "nolimits.urdf"
    urdf.write_text('<robot name="x"><link name="a"/><link name="b"/><joint name="j" '
                    'type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>'
                    '</joint></robot>')
    assert cli.main(["arm", "info", "--robot", str(urdf)]) == 2
    err = capfd.readouterr().err                       # file-descriptor level: C++ too
    assert len(err.strip().splitlines()) == 1, err
    assert "nolimits.urdf" in err and "pinocchio could not build it" in err
    assert "does not specify limits" in err            # urdfdom's reason, in the one line


# ------------------------------------------------------------ 10. degenerate designs
@pytest.mark.parametrize(("argv", "needle"), [
    (["--grid", "K=80:80:3"], "same value 80.0 (LO == HI); use --set K=80.0"),
    (["--grid", "K=80:80.00000000000001:4"], "repeated values"),
    (["--random", "Jl=uniform:6:6"], "draws the constant 6.0"),
    (["--random", "Jl=normal:8:0"], "draws the constant 8.0"),
    (["--random", "Jl=loguniform:7:7"], "draws the constant 7.0"),
])
def test_degenerate_sweep_designs_are_refused(argv, needle, capsys):
    _one_line_exit_2(["sweep", *argv, "--quiet"], capsys, needle)


# issue 23 case 1 with the real reproduce command (a finished run leaves no lock; the same
# inputs rewrite the same files; other inputs are refused unless --force): in
# tests/test_folders.py::test_reproduce_over_another_seed_never_mixes, which runs these
# reproductions anyway
