"""The reproduction's progress: it moves within every stage, and its elapsed time ticks."""

from __future__ import annotations

import io
import threading

import flexjoint.experiments.reproduction.run as run_mod
from flexjoint.experiments.beyond import beyond_summary


def test_beyond_reports_progress_in_order():
    calls = []
    beyond_summary(quick=True, seed=0, progress=lambda s, f: calls.append((s, f)))
    fracs = [f for _, f in calls]
    assert len(calls) >= 3
    assert fracs == sorted(fracs) and 0.0 <= fracs[0] and fracs[-1] <= 1.0
    assert len({s for s, _ in calls}) >= 3          # named parts, not one line


def test_run_reproduction_moves_within_each_stage(monkeypatch):
    # the stages' own work replaced by no-ops: what is tested is the callback sequence
    stages = tuple((name, text, frac, keys, tuple(lambda ctx: None for _ in sums))
                   for name, text, frac, keys, sums in run_mod.STAGES)
    monkeypatch.setattr(run_mod, "STAGES", stages)
    monkeypatch.setattr(run_mod, "FIGURE_BUILDERS",
                        {k: (lambda ctx: ctx.note("inside a builder", 0.35))   # absolute
                         for k in run_mod.FIGURE_BUILDERS})
    monkeypatch.setattr(run_mod, "build_claims", lambda cfg, summary: [])
    calls = []
    run_mod.run_reproduction(progress=lambda s, f: calls.append((s, f)))
    fracs = [f for _, f in calls]
    assert fracs == sorted(fracs)
    per_stage = {text: sum(1 for s, _ in calls if s == text) for _, text, *_ in stages}
    for _, text, _, keys, sums in stages:   # one step per figure and per summary
        assert per_stage[text] == len(keys) + len(sums), text


def test_cli_bar_ticks_between_callbacks(monkeypatch):
    import flexjoint.cli.reproduce as rep

    class Tty(io.StringIO):
        def isatty(self):
            return True

    err = Tty()
    monkeypatch.setattr(rep.sys, "stderr", err)
    prog = rep._Progress(True)
    refreshed = threading.Event()
    real = prog.bar.refresh

    def refresh(*a, **k):
        refreshed.set()
        return real(*a, **k)

    prog.bar.refresh = refresh
    prog("stage", 0.5)
    assert refreshed.wait(30.0)             # the ticker thread refreshed on its own
    prog.done()
    assert not prog._ticker.is_alive()
