"""The one result type of :func:`flexjoint.simulate`, filled by every backend.

Arrays have the time axis first, then the batch shape (``()`` for a single run), then — for
per-joint quantities of an n-joint plant — the joint axis ``n``. For the single joint
(``n = 1``) the joint axis is dropped (the paper's scalar views ``e1``, ``E``, ``s``, ...);
:meth:`SimulationResult.per_joint` always returns ``(N, *batch, n)``.

``success``/``status``/``message`` follow diffrax's ``RESULTS`` and scipy's ``OdeResult``:
every backend reports a :class:`Status` per batch member and a message; with
``on_failure="raise"`` (the default) a failure raises instead.
"""

from __future__ import annotations

import io
import json
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from flexjoint._io import atomic_write_bytes, atomic_write_json, json_default
from flexjoint.errors import FlexjointError, InvalidParameterError

__all__ = ["SimulationResult", "Status", "STATUS_MESSAGES", "HistoriesNotKeptError",
           "run_messages"]


class HistoriesNotKeptError(FlexjointError, AttributeError):
    """A history (``t``, ``x``, ``e1``, ...) was read from a reduced result
    (``simulate(..., reduce=...)`` keeps only ``result.metrics``)."""


class Status(IntEnum):
    """Outcome of one run (the compiled kernels use the same codes)."""

    SUCCESS = 0
    NONFINITE = 1
    #: the loop ran away: a state past ``max_abs_state`` (the kernels' own bound), or the link
    #: left its physical envelope around the plan (:data:`flexjoint.simulation.driver.
    #: ENVELOPE_RAD`); the message names the joint, the time and the bound
    DIVERGED = 2
    MAX_STEPS = 3
    STEP_UNDERFLOW = 4
    SOLVER_FAILED = 5


STATUS_MESSAGES = {
    Status.SUCCESS: "the integration reached the end of t_span",
    Status.NONFINITE: "a state, the control or the torque became non-finite",
    Status.DIVERGED: "the loop diverged (a state left its bound)",
    Status.MAX_STEPS: "the adaptive step budget (max_steps) was exhausted",
    Status.STEP_UNDERFLOW: "the adaptive step size underflowed",
    Status.SOLVER_FAILED: "the solver reported a failure",
}


_LAZY = ("u", "tau", "s", "e1", "e2", "E", "reference", "disturbance", "signals")


def run_messages(status, message: str, fallback_runs=None, fallback: str | None = None
                 ) -> np.ndarray:
    """Per-run messages from the statuses alone (what a backend without per-run texts
    gives): one run keeps ``message``; in a batch a successful run says success and a
    failed one its :data:`STATUS_MESSAGES` entry; a run re-run with the fixed step names
    the fallback."""
    st = np.asarray(status)
    if st.ndim == 0:
        return np.array(message, dtype=object)
    out = np.empty(st.shape, dtype=object)
    flat = st.reshape(-1)
    o = out.reshape(-1)
    known = {int(k): v for k, v in STATUS_MESSAGES.items()}
    for i, code in enumerate(flat.tolist()):
        o[i] = known.get(int(code), "failure")
    if fallback:
        fb = np.broadcast_to(np.asarray(fallback_runs, dtype=bool), st.shape).reshape(-1)
        for i in np.flatnonzero(fb):
            o[i] = f"{o[i]} (fallback: {fallback})"
    return out


class SimulationResult:
    """Time histories of one (batched) closed-loop simulation.

    Arrays have the time axis first and then the batch shape (``()`` for a single run).
    Immutable (attributes cannot be rebound). The derived histories (``u``, ``tau``, ``s``,
    ``e1``, ``e2``, ``E``, ``reference``, ``disturbance``, ``signals``) may be computed
    lazily from the saved states on first access (the single-run compiled adaptive path does
    so, bit for bit the values the kernel would have written); the values do not depend on
    when they are computed.

    Attributes
    ----------
    t : ndarray (N,)
        Times [s].
    x : ndarray ``(N, *batch, 4)``
        Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s].
    z : ndarray ``(N, *batch, n_states)``
        Controller internal states.
    u : ndarray ``(N, *batch)``
        Control input u = -τ_m/J_m [rad/s²].
    tau : ndarray ``(N, *batch)``
        Motor torque τ_m [N·m].
    s : ndarray ``(N, *batch)``
        Sliding variable [rad/s].
    e1, e2 : ndarray ``(N, *batch)``
        Motor tracking error ϑ̃ - ϑ [rad] (eq. 3) and its rate [rad/s].
    E : ndarray ``(N, *batch)``
        Residual vibration η - ϑ [rad] (eq. 4).
    reference : ndarray ``(3, N, *batch)``
        Tracked motor reference ϑ̃, ϑ̃', ϑ̃'' [rad, rad/s, rad/s²].
    disturbance : ndarray (N,) or (N, B)
        d(t) [N·m] (one column per run for per-run disturbances).
    metadata : dict
        Parameters, gains, integrator, dt, tolerances, initial-condition reading, ...
    status : ndarray of int, shape batch
        :class:`Status` of every run (0 = success).
    message : str
        What happened (the first failure's message, or success; it also names an
        integrator fallback).
    fallback : str or None
        ``solver="auto"`` only: why the chosen adaptive backend stopped and with which
        fixed-step backend the driver re-ran the problem (None: no fallback). A fallback is
        not a failure (the status says how the re-run ended) but it is never silent: it is
        here, in :attr:`message` and in ``metadata["fallback"]``.
    signals : dict of str -> ndarray
        Controller-specific signals (``"s"`` is also :attr:`s`).
    n_joints : int
        Joints of the plant.
    metrics : dict of str -> ndarray or float, or None
        A reduced run (``simulate(..., reduce=...)``): the per-run metrics of
        :mod:`flexjoint.simulation.reduce` (arrays of the batch shape; floats for one run).
        A reduced result keeps no histories: reading ``t``, ``x``, ``e1``, ... raises
        :class:`HistoriesNotKeptError`. None for a full result.
    fallback_runs : ndarray of bool, shape batch
        Runs that ``solver="auto"`` re-ran with the fixed step (see :attr:`fallback`).
    messages : ndarray of str (object), shape batch
        Each run's own message (success, or its failure: what, where, when; a run re-run
        with the fixed step says so); ``result[i].message`` is ``messages[i]``. For one
        run, a 0-d array holding :attr:`message`.

    Parameters
    ----------
    t, x, z, ...
        The attributes above. A result is made by :func:`~flexjoint.simulate` (or read by
        :meth:`load`), not by hand.

    Examples
    --------
    >>> import math
    >>> import flexjoint as fj
    >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
    >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 4.0))
    >>> run.success, run.x.shape, run.per_joint("e1").shape    # 0.5 ms steps, one joint
    (True, (8001, 4), (8001, 1))
    """

    def __init__(self, t, x, z, u=None, tau=None, s=None, e1=None, e2=None, E=None,
                 reference=None, disturbance=None, metadata=None, status=None,
                 message: str = STATUS_MESSAGES[Status.SUCCESS], signals=None,
                 n_joints: int = 1, *, lazy=None, fallback: str | None = None,
                 metrics: dict | None = None, fallback_runs=None, messages=None):
        """``lazy``: a callable ``lazy(name) -> dict`` returning (at least) the derived
        array ``name`` of ``_LAZY`` that was not given, called on its first access; results
        are kept, so each group is computed once. ``metrics`` (with ``t = x = z = None``):
        a reduced result."""
        if metadata is None:
            raise InvalidParameterError("SimulationResult needs metadata (a dict)")
        d = self.__dict__
        if metrics is not None:
            st = np.array(0) if status is None else np.asarray(status)
            d.update(_t=None, _x=None, _z=None, metadata=metadata, status=st,
                     message=message, n_joints=n_joints, fallback=fallback,
                     _data={}, _lazy=None, _batch_shape=tuple(st.shape),
                     _metrics={k: (float(v) if np.ndim(v) == 0 else np.asarray(v))
                               for k, v in metrics.items()},
                     _fallback_runs=(np.zeros(st.shape, dtype=bool) if fallback_runs is None
                                     else np.asarray(fallback_runs, dtype=bool)),
                     _messages=messages)
            return
        given = {"u": u, "tau": tau, "s": s, "e1": e1, "e2": e2, "E": E,
                 "reference": reference, "disturbance": disturbance, "signals": signals}
        missing = [k for k, v in given.items() if v is None and k != "signals"]
        if missing and lazy is None:
            raise InvalidParameterError(
                f"SimulationResult needs {', '.join(missing)} (or a lazy= callable)")
        data = {k: v for k, v in given.items() if v is not None}
        if lazy is None and "signals" not in data:
            data["signals"] = {}
        d["_t"] = t
        d["_x"] = x
        d["_z"] = z
        d["_metrics"] = None
        d["_batch_shape"] = tuple(np.shape(x)[1:-1])
        st = np.array(0) if status is None else status
        d["_fallback_runs"] = (np.full(np.shape(st), fallback is not None, dtype=bool)
                               if fallback_runs is None
                               else np.asarray(fallback_runs, dtype=bool))
        d["metadata"] = metadata        # a dict, or a callable building it on first access
        d["status"] = np.array(0) if status is None else status
        d["message"] = message
        d["n_joints"] = n_joints
        d["fallback"] = fallback
        d["_data"] = data
        d["_lazy"] = lazy
        d["_messages"] = messages

    def __setattr__(self, name, value):
        raise AttributeError(f"SimulationResult is immutable: cannot assign {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"SimulationResult is immutable: cannot delete {name!r}")

    @property
    def metadata(self) -> dict[str, Any]:
        """Parameters, gains, integrator, dt, tolerances, initial-condition reading, ..."""
        md = self.__dict__["metadata"]
        if callable(md):                    # built on first access (the driver's hot path)
            md = md()
            self.__dict__["metadata"] = md
        return md

    def _not_kept(self, name: str):
        raise HistoriesNotKeptError(
            f"result.{name} is not kept: this run was reduced to result.metrics "
            f"(simulate(..., reduce=...)); call simulate without reduce= (reduce=None) to "
            f"keep the histories")

    def _history(self, name: str) -> np.ndarray:
        """The stored history ``name`` (``t``, ``x``, ``z``); a reduced run has none."""
        if self.__dict__["_metrics"] is not None:
            self._not_kept(name)
        return self.__dict__["_" + name]

    @property
    def reduced(self) -> bool:
        """True for a reduced run (only :attr:`metrics`, no histories)."""
        return self.__dict__["_metrics"] is not None

    @property
    def metrics(self) -> dict[str, Any]:
        """The per-run metrics of a reduced run (``simulate(..., reduce=...)``):
        ``{name: ndarray of the batch shape}`` (a float for one run)."""
        m = self.__dict__["_metrics"]
        if m is None:
            raise InvalidParameterError(
                "result.metrics exists for reduced runs only: pass reduce=True (or metric "
                "names) to simulate, or call flexjoint.simulation.reduce.reduce_result(result)")
        return dict(m)

    @property
    def messages(self) -> np.ndarray:
        """Each run's own message (object array of the batch shape; see the class doc)."""
        m = self.__dict__.get("_messages")
        if callable(m):
            m = m()
        if m is None:
            m = run_messages(self.status, self.message, self.fallback_runs, self.fallback)
        m = np.asarray(m, dtype=object).reshape(np.shape(self.status))
        self.__dict__["_messages"] = m
        return m

    @property
    def fallback_runs(self) -> np.ndarray:
        """Runs re-run with the fixed step by ``solver="auto"`` (bool, shape batch)."""
        return self.__dict__["_fallback_runs"]

    @property
    def t(self) -> np.ndarray:
        """Times [s], (N,)."""
        return self._history("t")

    @property
    def x(self) -> np.ndarray:
        """Plant state (η, η̇, ϑ, ϑ̇) [rad, rad/s], ``(N, *batch, 4n)``."""
        return self._history("x")

    @property
    def z(self) -> np.ndarray:
        """Controller internal states, ``(N, *batch, n·n_states)``."""
        return self._history("z")

    def _derived(self, name: str):
        if self.__dict__["_metrics"] is not None:
            self._not_kept(name)
        data = self.__dict__["_data"]
        if name not in data:
            values = self.__dict__["_lazy"](name)   # the group of `name` (one or all)
            for k, v in values.items():
                data.setdefault(k, v)
            if all(k in data for k in _LAZY):
                self.__dict__["_lazy"] = None
        return data[name]

    @property
    def is_materialized(self) -> bool:
        """True once every derived history (u, tau, s, e1, ...) is computed."""
        return self.__dict__["_lazy"] is None

    def __getstate__(self):
        for k in (() if self.reduced else _LAZY):
            self._derived(k)
        self.metadata  # noqa: B018 - materialise a lazily built metadata dict
        self.messages  # noqa: B018 - and the per-run messages
        return dict(self.__dict__)

    def __setstate__(self, state):
        self.__dict__.update(state)

    def __repr__(self) -> str:
        if self.reduced:
            return (f"SimulationResult(reduced: {', '.join(self.__dict__['_metrics'])}, "
                    f"batch_shape={self.batch_shape}, n_joints={self.n_joints}, "
                    f"integrator={self.metadata.get('integrator')!r}, "
                    f"message={self.message!r})")
        return (f"SimulationResult(t: {self.t.size} points [{self.t[0]:g}, {self.t[-1]:g}] s, "
                f"batch_shape={self.batch_shape}, n_joints={self.n_joints}, "
                f"integrator={self.metadata.get('integrator')!r}, message={self.message!r})")

    @property
    def u(self) -> np.ndarray:
        """Control input u = -τ_m/J_m [rad/s²], ``(N, *batch)``."""
        return self._derived('u')

    @property
    def tau(self) -> np.ndarray:
        """Motor torque τ_m [N·m], ``(N, *batch)``."""
        return self._derived('tau')

    @property
    def s(self) -> np.ndarray:
        """Sliding variable [rad/s], ``(N, *batch)``."""
        return self._derived('s')

    @property
    def e1(self) -> np.ndarray:
        """Motor tracking error ϑ̃ - ϑ [rad] (eq. 3), ``(N, *batch)``."""
        return self._derived('e1')

    @property
    def e2(self) -> np.ndarray:
        """Its rate ϑ̃' - ϑ̇ [rad/s], ``(N, *batch)``."""
        return self._derived('e2')

    @property
    def E(self) -> np.ndarray:
        """Residual vibration η - ϑ [rad] (eq. 4), ``(N, *batch)``."""
        return self._derived('E')

    @property
    def reference(self) -> np.ndarray:
        """Tracked motor reference ϑ̃, ϑ̃', ϑ̃'' [rad, rad/s, rad/s²], ``(3, N, *batch)``."""
        return self._derived('reference')

    @property
    def disturbance(self) -> np.ndarray:
        """d(t) [N·m], (N,) or (N, B)."""
        return self._derived('disturbance')

    @property
    def signals(self) -> dict[str, np.ndarray]:
        """Controller-specific signals (``"s"`` is also :attr:`s`)."""
        return self._derived('signals')


    @property
    def success(self) -> bool:
        """True when every run reached the end of ``t_span``."""
        return bool(np.all(np.asarray(self.status) == Status.SUCCESS))

    @property
    def diverged(self) -> np.ndarray:
        """Runs whose loop ran away (:attr:`Status.DIVERGED`), shape ``batch_shape``."""
        return np.asarray(self.status) == Status.DIVERGED

    _PER_JOINT = ("u", "tau", "s", "e1", "e2", "E")

    def per_joint(self, name: str) -> np.ndarray:
        """Per-joint array ``name`` (one of u, tau, s, e1, e2, E) as ``(N, *batch, n)``.

        Parameters
        ----------
        name : {"u", "tau", "s", "e1", "e2", "E"}
            The history (units as the attribute of that name).

        Returns
        -------
        ndarray, shape ``(N, *batch, n)``
            A joint axis last, also for the single joint (``n = 1``).

        Raises
        ------
        InvalidParameterError
            Another name.

        Examples
        --------
        >>> import math
        >>> import flexjoint as fj
        >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
        >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 0.5))
        >>> run.u.shape, run.per_joint("u").shape          # single joint: a joint axis added
        ((1001,), (1001, 1))
        """
        if name not in self._PER_JOINT:
            raise InvalidParameterError(
                f"per_joint() takes one of {', '.join(self._PER_JOINT)}, got {name!r}")
        a = getattr(self, name)
        return a[..., None] if self.n_joints == 1 else a

    @property
    def link_angles(self) -> np.ndarray:
        """q(t) [rad], ``(N, *batch, n)``."""
        return self.x[..., : self.n_joints]

    @property
    def motor_angles(self) -> np.ndarray:
        """θ(t) [rad], ``(N, *batch, n)``."""
        n = self.n_joints
        return self.x[..., 2 * n: 3 * n]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.__dict__["_batch_shape"]

    @property
    def motor_angle(self) -> np.ndarray:
        """ϑ(t) [rad], shape ``(N, *batch)`` (single joint; else ``(N, *batch, n)``)."""
        return self.x[..., 2] if self.n_joints == 1 else self.motor_angles

    @property
    def link_angle(self) -> np.ndarray:
        """η(t) [rad], shape ``(N, *batch)`` (single joint; else ``(N, *batch, n)``)."""
        return self.x[..., 0] if self.n_joints == 1 else self.link_angles

    @property
    def failed(self) -> np.ndarray:
        """Batch members that diverged (``on_failure="flag"``; their arrays are NaN from the
        failure on), shape ``batch_shape``."""
        return np.asarray(self.metadata.get("failed", False), dtype=bool).reshape(
            self.batch_shape)

    _ARRAYS = ("t", "x", "z", "u", "tau", "s", "e1", "e2", "E", "reference", "disturbance")

    def __getitem__(self, index: int) -> SimulationResult:
        """One member of a batched result (``result[i]``)."""
        if not self.batch_shape:
            raise InvalidParameterError("result is not batched; index only batched results")
        b = self.batch_shape[0]
        if not isinstance(index, (int, np.integer)) or not -b <= index < b:
            raise InvalidParameterError(f"batch index must be an int in [-{b}, {b}), got {index!r}")
        md = dict(self.metadata)
        ctrl = md.get("controller")
        if isinstance(ctrl, list):
            md["controller"] = ctrl[index]
        for key in ("reference", "plant", "disturbance"):
            if isinstance(md.get(key), list):
                md[key] = md[key][index]
        if isinstance(md.get("failed"), list):
            md["failed"] = md["failed"][index]
        md["batch_index"] = int(index)
        st = np.asarray(self.status)[index] if np.ndim(self.status) else self.status
        msg = str(self.messages[index])
        if self.reduced:
            return SimulationResult(
                None, None, None, metadata=md, status=st, message=msg,
                n_joints=self.n_joints, fallback=self.fallback,
                metrics={k: np.asarray(v)[index] for k, v in self.metrics.items()},
                fallback_runs=self.fallback_runs[index])
        return SimulationResult(
            t=self.t, x=self.x[:, index], z=self.z[:, index], u=self.u[:, index],
            tau=self.tau[:, index], s=self.s[:, index], e1=self.e1[:, index],
            e2=self.e2[:, index], E=self.E[:, index], reference=self.reference[:, :, index],
            disturbance=(self.disturbance[:, index] if self.disturbance.ndim > 1
                         else self.disturbance), metadata=md,
            status=st, message=msg, n_joints=self.n_joints,
            signals={k: v[:, index] for k, v in self.signals.items()}, fallback=self.fallback,
            fallback_runs=self.fallback_runs[index],
        )

    def to_dict(self, *, arrays: bool = True) -> dict[str, Any]:
        """JSON-friendly dict (``arrays=False`` keeps only the metadata).

        Parameters
        ----------
        arrays : bool
            Include the histories (as lists; unit-suffixed keys such as ``disturbance_Nm``).

        Returns
        -------
        dict
            ``metadata``, ``success``, ``status``, ``message``, ``fallback`` (and the
            metrics of a reduced result, the histories with ``arrays=True``).

        Examples
        --------
        >>> import math
        >>> import flexjoint as fj
        >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
        >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 0.5))
        >>> sorted(run.to_dict(arrays=False))
        ['fallback', 'message', 'metadata', 'status', 'success']
        >>> len(run.to_dict()["t_s"])                       # 0.5 ms samples over 0.5 s
        1001
        """
        d: dict[str, Any] = {"metadata": self.metadata, "success": self.success,
                             "status": np.asarray(self.status).tolist(),
                             "message": self.message, "fallback": self.fallback}
        if self.batch_shape:
            d["messages"] = self.messages.tolist()
        if self.reduced:
            d["metrics"] = {k: np.asarray(v).tolist() for k, v in self.metrics.items()}
            d["diverged"] = self.diverged.tolist()
            return d
        if arrays:
            d.update({
                "t_s": self.t.tolist(), "x": self.x.tolist(), "z": self.z.tolist(),
                "u_rad_per_s2": self.u.tolist(), "tau_Nm": self.tau.tolist(),
                "s_rad_per_s": self.s.tolist(), "e1_rad": self.e1.tolist(),
                "e2_rad_per_s": self.e2.tolist(), "E_rad": self.E.tolist(),
                "reference": self.reference.tolist(), "disturbance_Nm": self.disturbance.tolist(),
            })
        return d

    def save(self, path) -> Path:
        """Write ``.npz`` (arrays + metadata JSON) or ``.json`` (:meth:`to_dict`), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Target file, ending in ``.npz`` or ``.json``.

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        InvalidParameterError
            Another suffix, or ``.npz`` for a reduced result (it has no histories).

        Examples
        --------
        >>> import math
        >>> import pathlib
        >>> import tempfile
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
        >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 0.5))
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.npz"
        >>> run.save(path) == path
        True
        """
        path = Path(path)
        if self.reduced and path.suffix == ".npz":
            raise InvalidParameterError(
                f"a reduced result has no histories to write to {str(path)!r}; save it as "
                ".json (its metrics), or simulate without reduce=")
        if path.suffix == ".json":
            return atomic_write_json(path, self.to_dict())
        if path.suffix == ".npz":
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: getattr(self, k) for k in self._ARRAYS},
                                metadata=np.array(json.dumps(self.metadata, default=json_default)),
                                status=np.asarray(self.status), message=np.array(self.message),
                                n_joints=np.array(self.n_joints))
            return atomic_write_bytes(path, buf.getvalue())
        raise InvalidParameterError(
            f"path must end in .npz or .json, got {str(path)!r}; choose one of these formats"
        )

    @classmethod
    def load(cls, path) -> SimulationResult:
        """Read a result written by :meth:`save` (``.npz`` only).

        Parameters
        ----------
        path : str or os.PathLike
            A ``.npz`` file written by :meth:`save`.

        Returns
        -------
        SimulationResult
            Equal arrays, metadata and status.

        Examples
        --------
        >>> import math
        >>> import pathlib
        >>> import tempfile
        >>> import numpy as np
        >>> import flexjoint as fj
        >>> plan = fj.HOTP(0.0, 3.0, start=0.0, end=math.radians(10))
        >>> run = fj.simulate(fj.JointParams.paper(), fj.FixedTimeNTSMC(xi=0.35), plan, (0.0, 0.5))
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "run.npz"
        >>> back = fj.SimulationResult.load(run.save(path))
        >>> back.success, bool(np.array_equal(back.x, run.x))
        (True, True)
        """
        with np.load(Path(path), allow_pickle=False) as f:
            data = {k: f[k] for k in cls._ARRAYS}
            md = json.loads(str(f["metadata"]))
            extra = {}
            if "status" in f.files:
                extra = {"status": f["status"], "message": str(f["message"]),
                         "n_joints": int(f["n_joints"]), "fallback": md.get("fallback")}
        return cls(**data, metadata=md, **extra)
