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
from flexjoint.errors import InvalidParameterError

__all__ = ["SimulationResult", "Status", "STATUS_MESSAGES"]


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
    """

    def __init__(self, t, x, z, u=None, tau=None, s=None, e1=None, e2=None, E=None,
                 reference=None, disturbance=None, metadata=None, status=None,
                 message: str = STATUS_MESSAGES[Status.SUCCESS], signals=None,
                 n_joints: int = 1, *, lazy=None, fallback: str | None = None):
        """``lazy``: a callable ``lazy(name) -> dict`` returning (at least) the derived
        array ``name`` of ``_LAZY`` that was not given, called on its first access; results
        are kept, so each group is computed once."""
        if metadata is None:
            raise InvalidParameterError("SimulationResult needs metadata (a dict)")
        given = {"u": u, "tau": tau, "s": s, "e1": e1, "e2": e2, "E": E,
                 "reference": reference, "disturbance": disturbance, "signals": signals}
        missing = [k for k, v in given.items() if v is None and k != "signals"]
        if missing and lazy is None:
            raise InvalidParameterError(
                f"SimulationResult needs {', '.join(missing)} (or a lazy= callable)")
        data = {k: v for k, v in given.items() if v is not None}
        if lazy is None and "signals" not in data:
            data["signals"] = {}
        d = self.__dict__
        d["t"] = t
        d["x"] = x
        d["z"] = z
        d["metadata"] = metadata        # a dict, or a callable building it on first access
        d["status"] = np.array(0) if status is None else status
        d["message"] = message
        d["n_joints"] = n_joints
        d["fallback"] = fallback
        d["_data"] = data
        d["_lazy"] = lazy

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

    def _derived(self, name: str):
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
        for k in _LAZY:
            self._derived(k)
        self.metadata  # noqa: B018 - materialise a lazily built metadata dict
        return dict(self.__dict__)

    def __setstate__(self, state):
        self.__dict__.update(state)

    def __repr__(self) -> str:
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
        """Per-joint array ``name`` (one of u, tau, s, e1, e2, E) as ``(N, *batch, n)``."""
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
        return tuple(self.x.shape[1:-1])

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
        return SimulationResult(
            t=self.t, x=self.x[:, index], z=self.z[:, index], u=self.u[:, index],
            tau=self.tau[:, index], s=self.s[:, index], e1=self.e1[:, index],
            e2=self.e2[:, index], E=self.E[:, index], reference=self.reference[:, :, index],
            disturbance=(self.disturbance[:, index] if self.disturbance.ndim > 1
                         else self.disturbance), metadata=md,
            status=np.asarray(self.status)[index] if np.ndim(self.status) else self.status,
            message=self.message, n_joints=self.n_joints,
            signals={k: v[:, index] for k, v in self.signals.items()}, fallback=self.fallback,
        )

    def to_dict(self, *, arrays: bool = True) -> dict[str, Any]:
        """JSON-friendly dict (``arrays=False`` keeps only the metadata)."""
        d: dict[str, Any] = {"metadata": self.metadata, "success": self.success,
                             "status": np.asarray(self.status).tolist(),
                             "message": self.message, "fallback": self.fallback}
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
        """Write ``.npz`` (arrays + metadata JSON) or ``.json`` (:meth:`to_dict`), atomically."""
        path = Path(path)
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
        """Read a result written by :meth:`save` (``.npz`` only)."""
        with np.load(Path(path), allow_pickle=False) as f:
            data = {k: f[k] for k in cls._ARRAYS}
            md = json.loads(str(f["metadata"]))
            extra = {}
            if "status" in f.files:
                extra = {"status": f["status"], "message": str(f["message"]),
                         "n_joints": int(f["n_joints"]), "fallback": md.get("fallback")}
        return cls(**data, metadata=md, **extra)
