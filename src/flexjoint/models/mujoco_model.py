"""An independent MuJoCo model of an elastic-joint arm (optional extra ``[mujoco]``).

MuJoCo has no elastic joint; the model is built the way a MuJoCo user would build one:

* the links are the rigid arm (for ``planar2`` an MJCF written from the same numbers, for
  a URDF arm MuJoCo's own URDF import of the same file);
* one *rotor body per joint* hangs from the world on its own hinge, with inertia ``B_i``
  about the hinge and its centre of mass on the axis (no gravity torque, no coupling to the
  link motion: Spong's reduced model neglects the gyroscopic rotor-link coupling);
* a *fixed tendon* ``L_i = θ_i − q_i`` with ``stiffness = K_i``, ``damping = D_i`` and
  ``springlength = 0`` couples rotor and link: MuJoCo applies ``−K_i(θ_i − q_i) − D_i(θ̇_i − q̇_i)``
  to the rotor and the opposite to the link, i.e. the joint spring;
* link damping ``D_l`` and motor friction ``F_m`` are the hinges' ``damping``;
* joint limits, armature and friction loss of an imported URDF are removed (the Spong
  plant has none), contacts are disabled.

Torques enter as ``qfrc_applied`` on the rotor hinges. :func:`replay_torque` integrates with
MuJoCo's RK4 at a fixed step and evaluates the torque at the middle of each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexjoint.errors import InvalidParameterError
from flexjoint.models.links import MissingDependencyError, Planar2Links, URDFLinks, load_urdf_text

__all__ = ["require_mujoco", "MujocoArm", "build_mujoco_model", "replay_torque", "planar2_mjcf"]


def require_mujoco():
    """Import mujoco or raise :class:`MissingDependencyError` naming the install command."""
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is installed in CI
        raise MissingDependencyError(
            "the MuJoCo cross-check needs mujoco, which is not installed; install it with "
            "pip install \"flexjoint[mujoco]\"") from exc
    return mujoco


def planar2_mjcf(links: Planar2Links) -> str:
    """MJCF of the two rigid rods of :class:`Planar2Links` (x-z plane, hinges about −y)."""
    def body(i, m, length, pos, inner=""):
        inertia = m * length**2 / 12.0
        return (f'<body name="link{i}" pos="{pos!r} 0 0">'
                f'<joint name="joint{i}" type="hinge" axis="0 -1 0"/>'
                f'<inertial pos="{length / 2.0!r} 0 0" mass="{m!r}" '
                f'diaginertia="1e-9 {inertia!r} {inertia + 1e-9!r}"/>{inner}</body>')

    inner = body(2, links.m2, links.l2, links.l1)
    return ('<mujoco model="planar2"><compiler angle="radian"/><worldbody>'
            + body(1, links.m1, links.l1, 0.0, inner) + "</worldbody></mujoco>")


@dataclass
class MujocoArm:
    """A compiled MuJoCo model of an elastic-joint arm and the addresses of its coordinates."""

    model: object
    data: object
    link_qpos: np.ndarray
    link_dof: np.ndarray
    rotor_qpos: np.ndarray
    rotor_dof: np.ndarray
    xml: str
    n_joints: int

    def set_state(self, x) -> None:
        n = self.n_joints
        x = np.asarray(x, dtype=float)
        d = self.data
        d.qpos[self.link_qpos] = x[:n]
        d.qvel[self.link_dof] = x[n:2 * n]
        d.qpos[self.rotor_qpos] = x[2 * n:3 * n]
        d.qvel[self.rotor_dof] = x[3 * n:]
        d.time = 0.0
        d.qfrc_applied[:] = 0.0

    def state(self) -> np.ndarray:
        d = self.data
        return np.concatenate([d.qpos[self.link_qpos], d.qvel[self.link_dof],
                               d.qpos[self.rotor_qpos], d.qvel[self.rotor_dof]])


def _link_spec(arm):
    """MjSpec of the rigid links and the names of the n actuated joints."""
    mujoco = require_mujoco()
    links = arm.links
    if isinstance(links, Planar2Links):
        return mujoco.MjSpec.from_string(planar2_mjcf(links)), ["joint1", "joint2"]
    if isinstance(links, URDFLinks):
        text, names = load_urdf_text(links.path)
        try:
            spec = mujoco.MjSpec.from_string(text)
        except ValueError as exc:
            raise InvalidParameterError(
                f"URDF {links.path!r}: MuJoCo could not load it: {exc}") from None
        return spec, names
    raise InvalidParameterError(
        f"no MuJoCo model for links of type {type(links).__name__}; use Planar2Links or "
        "URDFLinks")


def _coef(mujoco, current, value: float):
    """A linear coefficient in MuJoCo's format: a float (MuJoCo 3) or ``[c1, c2, c3]`` (MuJoCo 4,
    where stiffness/damping are polynomial coefficients; the first is the linear one)."""
    if np.ndim(current) == 0:
        return value
    out = np.zeros(np.shape(current))
    out[0] = value
    return out


def build_mujoco_model(arm, *, timestep: float = 1e-4) -> MujocoArm:
    """Compile the MuJoCo model of ``arm`` (see the module docstring).

    The model is assembled with MuJoCo's ``MjSpec`` (no XML round trip, so no rounding of
    the URDF's numbers).

    Parameters
    ----------
    arm : ElasticJointArm
        Planar2 or URDF arm.
    timestep : float
        MuJoCo step [s] (RK4 integrator).
    """
    mujoco = require_mujoco()
    spec, names = _link_spec(arm)
    g0 = arm.links.g0 if isinstance(arm.links, Planar2Links) else arm.links.gravity_value
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -float(g0)]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    joints = {j.name: j for j in spec.joints}
    for i, name in enumerate(names):
        j = joints.get(name)
        if j is None:
            raise InvalidParameterError(f"MuJoCo model lost joint {name!r}")
        # the Spong model has no joint limits, armature or friction loss
        j.damping = _coef(mujoco, j.damping, float(arm.D_l[i]))
        j.armature = 0.0
        j.frictionloss = 0.0
        j.stiffness = _coef(mujoco, j.stiffness, 0.0)
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for i in range(arm.n_joints):
        b = spec.worldbody.add_body(name=f"fj_rotor{i}", pos=[0.0, 10.0 + i, 0.0])
        rj = b.add_joint(name=f"fj_rotor{i}", type=mujoco.mjtJoint.mjJNT_HINGE,
                         axis=[0.0, 0.0, 1.0])
        rj.damping = _coef(mujoco, rj.damping, float(arm.F_m[i]))
        bi = float(arm.B[i])
        b.mass = 1.0
        b.ipos = [0.0, 0.0, 0.0]  # centre of mass on the hinge axis (no gravity torque)
        b.iquat = [1.0, 0.0, 0.0, 0.0]
        b.inertia = [bi, bi, bi]
        b.explicitinertial = True
    for i, name in enumerate(names):
        t = spec.add_tendon(name=f"fj_spring{i}")
        t.stiffness = _coef(mujoco, t.stiffness, float(arm.K[i]))
        t.damping = _coef(mujoco, t.damping, float(arm.D[i]))
        t.springlength = [0.0, 0.0]
        t.wrap_joint(f"fj_rotor{i}", 1.0)
        t.wrap_joint(name, -1.0)
    model = spec.compile()
    data = mujoco.MjData(model)

    def addr(jname):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jname)
        return int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])

    la = np.array([addr(nm) for nm in names])
    ra = np.array([addr(f"fj_rotor{i}") for i in range(arm.n_joints)])
    try:
        xml = spec.to_xml()
    except Exception:  # noqa: BLE001 - the XML is informative only
        xml = ""
    return MujocoArm(model=model, data=data, link_qpos=la[:, 0], link_dof=la[:, 1],
                     rotor_qpos=ra[:, 0], rotor_dof=ra[:, 1], xml=xml, n_joints=arm.n_joints)


def replay_torque(mj: MujocoArm, x0, torque, t_end: float, *, t_out=None, torque_limit=None):
    """Integrate the MuJoCo arm open loop under a torque history.

    Parameters
    ----------
    mj : MujocoArm
        From :func:`build_mujoco_model`.
    x0 : array_like, shape (4n,)
        Initial state ``(q, q̇, θ, θ̇)``.
    torque : callable
        ``torque(t) -> (n,)`` motor torques [N·m], evaluated at the middle of each step.
    t_end : float
        Final time [s] (a whole number of steps is taken: ``round(t_end / timestep)``).
    t_out : array_like, optional
        Output times (default every step), each rounded to the nearest step.
    torque_limit : array_like, optional
        Clip the torques to ``±torque_limit`` (as the plant's saturation).

    Returns
    -------
    t, x : ndarray
        Times ``(m,)`` and states ``(m, 4n)``.
    """
    mujoco = require_mujoco()
    dt = float(mj.model.opt.timestep)
    n_steps = int(round(t_end / dt))
    if t_out is None:
        keep = np.arange(n_steps + 1)
    else:
        keep = np.clip(np.rint(np.asarray(t_out, dtype=float) / dt).astype(int), 0, n_steps)
    mj.set_state(x0)
    mujoco.mj_forward(mj.model, mj.data)
    out = np.empty((keep.size, 4 * mj.n_joints))
    want = {}
    for j, k in enumerate(keep):
        want.setdefault(int(k), []).append(j)
    d = mj.data
    for k in range(n_steps + 1):
        if k in want:
            s = mj.state()
            for j in want[k]:
                out[j] = s
        if k == n_steps:
            break
        tau = np.asarray(torque((k + 0.5) * dt), dtype=float)
        if torque_limit is not None:
            tau = np.clip(tau, -np.asarray(torque_limit), np.asarray(torque_limit))
        d.qfrc_applied[mj.rotor_dof] = tau
        mujoco.mj_step(mj.model, d)
    return keep * dt, out
