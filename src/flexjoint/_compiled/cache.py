"""Is a kernel in numba's on-disk cache? (the CLI's "compiling kernels" notice)

Every kernel of :mod:`flexjoint._compiled` is ``@njit(cache=True)``: its first use on a
machine (or after its source changed) compiles it, which takes seconds to a minute; later
processes load it from the cache in milliseconds. :func:`kernels_cold` tells, *without
compiling anything*, whether the entry kernels of a path are missing from the cache, and
:func:`compile_estimate_s` how long compiling them takes, so that a command can say so
before it starts. The library itself never prints: the CLI calls these.

The check reads numba's cache index of each dispatcher (its ``.nbi`` file, which numba
empties when the source file changed) and looks for an entry compiled for this machine
(same target triple, CPU and features) from this bytecode. It relies on numba internals:
when they cannot be read the answer is "unknown" (``None``), and callers say nothing.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["PATH_KERNELS", "PATH_PARALLEL", "COMPILE_CPU_S", "dispatchers", "kernels_cold",
           "compile_estimate_s", "path_cold_estimate"]

#: the kernels a default path calls from Python ("module:function" of flexjoint._compiled)
#: — the dispatchers a warm run loads from the cache (callees are linked into them)
PATH_KERNELS: dict[str, tuple[str, ...]] = {
    # simulate() / track at the default 2 kHz sampled controller (both laws: one kernel)
    "simulate": ("closed_loop:rk4_zoh_integrate",),
    "track": ("closed_loop:rk4_zoh_integrate",),
    # montecarlo: simulate(..., reduce=...) of the 2 kHz sampled controller, both laws
    # (the sampled study kernel, metrics inside)
    "montecarlo": ("lanes:study_zoh_batch_lanes",),
    # the track sweep: the sampled RK4, parallel over the runs of a group
    "sweep": ("closed_loop:rk4_zoh_batch",),
    # arm track (planar2 default): the compiled arm closed loop
    "arm track": ("arm:arm_rk4",),
    # the reproduction: tracking figures (sampled and continuous RK4 batches), the PSO,
    # the Monte Carlo of "beyond" (lanes), the multi-link arm study, the digital study
    # (its continuous reference: one reduced DOP853 run; the sampled single joint; the
    # planar2 continuous and digital loops) — what a warm `flexjoint reproduce` loads
    "reproduce": ("closed_loop:rk4_zoh_batch", "closed_loop:rk4_batch", "pso:pso_hotp",
                  "lanes:study_zoh_batch_lanes", "arm:arm_rk4", "study_kernels:study_dop853",
                  "digital:digital_batch", "arm:arm_dop853", "digital:arm_digital_rk4"),
}

#: processes that compile a path's kernels side by side (``reproduce`` forks its arm study,
#: digital study and Monte Carlo warm-up at the start); the estimate divides by
#: ``min(this, usable cores)``
PATH_PARALLEL: dict[str, int] = {"reproduce": 2}

#: CPU seconds to compile each entry kernel with everything it calls, measured with a fresh
#: NUMBA_CACHE_DIR (benchmarks/compile_cost.py: cold minus warm CPU time of the scenario
#: that needs only this kernel); used for the notice's "about N s"
COMPILE_CPU_S: dict[str, float] = {
    # track --duration 4: cold 8.4 s CPU, warm 1.8 s (simulate(): 9.1/1.8 fixed-time,
    # 9.5/1.6 finite-time)
    "closed_loop:rk4_zoh_integrate": 7.0,
    "closed_loop:rk4_integrate": 6.0,
    # sweep --grid plant.K=100:120:2: cold 8.6 s CPU, warm 1.3 s
    "closed_loop:rk4_zoh_batch": 7.3,
    # not measured alone: as rk4_zoh_batch, and a small PSO kernel
    "closed_loop:rk4_batch": 7.3,
    "pso:pso_hotp": 5.0,
    # arm track --goal 60 -30 (planar2): cold 33.5 s CPU, warm 1.1 s
    "arm:arm_rk4": 32.4,
    # simulate(reduce=...) of the continuous loop: together 37.5 s (the continuous
    # montecarlo: cold 39.0 s CPU, warm 1.5 s); split by kernel size
    "study_kernels:study_rk4_batch": 12.5,
    "study_kernels:study_dop853_batch": 25.0,
    # montecarlo --samples 4 (2 kHz): cold 8.4 s CPU, warm 2.5 s
    "study_kernels:study_zoh_batch": 5.9,
    # montecarlo --samples 4 (2 kHz, the lanes kernel): cold 16.0 s CPU, warm ~3 s
    "lanes:study_zoh_batch_lanes": 13.0,
    # the reproduction's digital study, measured in its worker on a cold cache at load 8
    # (CPU inflated ~1.2x there): one reduced DOP853 run (the scalar study kernel and the
    # DOP853 core) 21.4 s, the sampled batch 7.5 s, the planar2 continuous loop 11.2 s
    # (arm_rhs/chain_rhs shared with arm_rk4: alone it compiles them too, ~30 s), the
    # planar2 digital loop 10.0 s
    "study_kernels:study_dop853": 17.0,
    "digital:digital_batch": 6.0,
    "arm:arm_dop853": 9.0,
    "digital:arm_digital_rk4": 8.0,
}


def dispatchers() -> dict[str, object]:
    """Every numba dispatcher defined in the imported ``flexjoint._compiled`` modules,
    keyed ``"module:function"`` (for counting specialisations: ``len(d.signatures)``)."""
    import sys

    from numba.core.registry import CPUDispatcher

    out = {}
    for modname, mod in list(sys.modules.items()):
        if not modname.startswith("flexjoint._compiled.") or mod is None:
            continue
        short = modname.rsplit(".", 1)[1]
        for name, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == modname:
                out[f"{short}:{name}"] = obj
    return out


def _kernel_module(mod: str):
    """The kernel module ``flexjoint._compiled.<mod>`` (literal imports, so the import graph
    stays readable; an unknown name is a KeyError the callers treat as "unknown")."""
    if mod == "closed_loop":
        from flexjoint._compiled import closed_loop as m
    elif mod == "arm":
        from flexjoint._compiled import arm as m
    elif mod == "pso":
        from flexjoint._compiled import pso as m
    elif mod == "study_kernels":
        from flexjoint._compiled import study_kernels as m
    elif mod == "chain":
        from flexjoint._compiled import chain as m
    elif mod == "lanes":
        from flexjoint._compiled import lanes as m
    elif mod == "digital":
        from flexjoint._compiled import digital as m
    else:
        raise KeyError(mod)
    return m


def _dispatcher(name: str):
    mod, func = name.split(":")
    return getattr(_kernel_module(mod), func)


def _is_cached(d) -> bool:
    """True if the cache index of dispatcher ``d`` has an entry for this machine and this
    bytecode (the source stamp is checked by numba: a changed file reads as empty)."""
    cache = d._cache
    codegen = d.targetctx.codegen()
    probe = cache._index_key(None, codegen)      # (sig, magic tuple, bytecode hashes)
    index = cache._cache_file._load_index()
    return any(isinstance(k, tuple) and len(k) == 3 and k[1] == probe[1] and k[2] == probe[2]
               for k in index)


def kernels_cold(names: Iterable[str]) -> list[str] | None:
    """The kernels of ``names`` ("module:function") not in numba's on-disk cache.

    ``[]``: all warm (their first call loads them); a non-empty list: those compile on
    first call; ``None``: unknown (numba's cache internals could not be read, or JIT is
    disabled) — assume warm. Compiles nothing; imports the kernel modules.
    """
    try:
        from numba.core import config

        if config.DISABLE_JIT:
            return None
        cold = []
        for n in names:
            d = _dispatcher(n)
            if d.signatures:          # compiled (or loaded) in this process already
                continue
            if not _is_cached(d):
                cold.append(n)
        return cold
    except Exception:  # noqa: BLE001 - numba internals: unknown means "say nothing"
        return None


def compile_estimate_s(names: Iterable[str]) -> float:
    """Indicative seconds to compile the kernels ``names`` (from :data:`COMPILE_CPU_S`)."""
    return float(sum(COMPILE_CPU_S.get(n, 10.0) for n in names))


def path_cold_estimate(path: str) -> float:
    """Seconds of compilation the default ``path`` (a key of :data:`PATH_KERNELS`) needs
    before it runs on this machine: 0.0 when its kernels are cached (or unknown)."""
    cold = kernels_cold(PATH_KERNELS[path])
    if not cold:
        return 0.0
    import os

    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:          # not on Linux
        cores = os.cpu_count() or 1
    return compile_estimate_s(cold) / max(1, min(PATH_PARALLEL.get(path, 1), cores))
