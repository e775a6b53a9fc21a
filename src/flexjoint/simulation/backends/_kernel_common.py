"""What the compiled backends share around a kernel call: the numba thread count of one
batched call and the message of an arm kernel's failure status.

:func:`numba_threads` (a context manager) and :func:`arm_failure` are used by the
``"digital"`` backend; the ``"*-compiled"`` and arm backends repeat the same two blocks and can
call them as they are.
"""

from __future__ import annotations

from contextlib import contextmanager

__all__ = ["numba_threads", "arm_failure"]


@contextmanager
def numba_threads(n_threads: int | None):
    """Run the block with ``n_threads`` numba threads (None: unchanged; capped to 1 …
    :func:`flexjoint._compiled.closed_loop.max_threads`), restoring the count afterwards."""
    import numba

    from flexjoint._compiled.closed_loop import max_threads

    old = numba.get_num_threads()
    if n_threads is not None:
        numba.set_num_threads(max(1, min(int(n_threads), max_threads())))
    try:
        yield
    finally:
        numba.set_num_threads(old)


#: the arm state's five per-joint quantities, in the kernels' order
ARM_STATE_NAMES = ("q", "q_dot", "theta", "theta_dot", "z")


def arm_failure(method: str, status: int, t_fail: float, quantity: int, n: int, fix: str,
                *, beyond: str = "state") -> tuple[str, str]:
    """``(quantity name, message)`` of an arm kernel's failure: ``quantity`` indexes the
    state (5n: q, q̇, θ, θ̇, z per joint), then the torques (n), else ``beyond``."""
    from flexjoint._compiled.closed_loop import STATUS_MESSAGES

    qi = int(quantity)
    name = (f"{ARM_STATE_NAMES[qi // n]}[{qi % n}]" if 0 <= qi < 5 * n else
            f"tau[{qi - 5 * n}]" if qi < 6 * n else beyond)
    msg = (f"{method} simulation failed at t={float(t_fail):.6g} s: "
           f"{STATUS_MESSAGES.get(int(status), 'failure')} ({name}); {fix}")
    return name, msg
