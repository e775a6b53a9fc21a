"""Animations of a closed-loop run: GIF (Pillow) or MP4 (imageio-ffmpeg).

:func:`animate_joint` draws the single flexible joint as a stick figure: the motor disc
with its angle ϑ, the link at η (hanging down at η = 0, gravity torque ``Mgl sin η``), the
motor reference ϑ̃ as a dashed ghost, and the deflection ``E = η − ϑ`` exaggerated by a
factor on request (drawn link at ``ϑ + k·E``), next to the trace of E with a moving cursor.

Frames are rendered with matplotlib's Agg canvas (no pyplot state). GIFs are written with
Pillow (a matplotlib dependency); MP4 needs ``imageio-ffmpeg`` (``pip install
imageio-ffmpeg``, or ``pip install "flexjoint[video]"``), which ships an ffmpeg binary.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from flexjoint.errors import InvalidParameterError, check_positive

__all__ = ["FORMATS", "check_target", "joint_frames", "animate_joint", "arm_frames",
           "animate_arm", "write_frames"]

#: file suffix -> what writes it
FORMATS = {".gif": "Pillow", ".mp4": "imageio-ffmpeg"}
_R2D = 180.0 / math.pi


def check_target(path: str | os.PathLike) -> Path:
    """Validate an animation file name (suffix, and for MP4 that imageio-ffmpeg is there).

    Raises
    ------
    InvalidParameterError
        Unknown suffix, or ``.mp4`` without ``imageio-ffmpeg`` (the message names the
        install command).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in FORMATS:
        raise InvalidParameterError(
            f"animation file must end in .gif or .mp4, got {str(p)!r}; e.g. --animate run.gif")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise InvalidParameterError(
                "writing MP4 needs imageio-ffmpeg, which is not installed; install it with: "
                "pip install imageio-ffmpeg (or write a GIF: --animate FILE.gif)") from None
    else:
        try:
            import PIL  # noqa: F401
        except ImportError:  # pragma: no cover - matplotlib depends on Pillow
            raise InvalidParameterError(
                "writing GIF needs Pillow; install it with: pip install pillow") from None
    return p


def joint_frames(result, *, fps: float = 20.0, exaggerate: float = 1.0,
                 size: tuple[int, int] = (640, 320), title: str = ""):
    """Yield RGB frames (uint8 arrays, ``(height, width, 3)``) of a single-joint run.

    Parameters
    ----------
    result : SimulationResult
        One (unbatched) run.
    fps : float
        Frames per second of simulated time (one frame every ``1/fps`` s) [1/s].
    exaggerate : float
        Factor k >= 1 applied to the deflection E = η − ϑ in the stick figure (1 = true).
    size : (int, int)
        Frame width and height [pixel] (even numbers suit MP4).
    title : str
        Figure title.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if result.batch_shape:
        raise InvalidParameterError("animate one run; index a batched result first (result[i])")
    fps = check_positive("fps", fps, unit="1/s")
    exaggerate = check_positive("exaggerate", exaggerate)
    t = np.asarray(result.t)
    if t.size < 2:
        raise InvalidParameterError("the run has fewer than 2 samples; nothing to animate")
    times = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    idx = np.minimum(np.searchsorted(t, times), t.size - 1)
    eta, theta, ref = result.link_angle, result.motor_angle, result.reference[0]
    E = result.E * _R2D
    dpi = 80
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.05, 0.42, 0.85))
    ax.set_aspect("equal")
    ax.set_xlim(-1.25, 1.25)
    ax.set_ylim(-1.25, 1.25)
    ax.set_xticks([])
    ax.set_yticks([])
    from matplotlib.patches import Circle

    ax.add_patch(Circle((0, 0), 0.22, fc="0.85", ec="0.3", zorder=2))
    (ghost,) = ax.plot([], [], "k--", lw=1.2, label="reference ϑ̃", zorder=1)
    (motor,) = ax.plot([], [], color="#1f77b4", lw=3, label="motor ϑ", zorder=3)
    (link,) = ax.plot([], [], "-o", color="#ff7f0e", lw=4, ms=9, zorder=2,
                      label="link η" + (f" (E × {exaggerate:g})" if exaggerate != 1 else ""))
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    clock = ax.text(-1.2, -1.2, "", fontsize=9, va="bottom")
    tr = fig.add_axes((0.55, 0.17, 0.42, 0.68))
    tr.plot(t, E, lw=1.2, color="#ff7f0e")
    tr.set_xlim(t[0], t[-1])
    tr.set_xlabel("time t [s]", fontsize=9)
    tr.set_ylabel("E = η − ϑ [deg]", fontsize=9)
    tr.tick_params(labelsize=8)
    tr.grid(True, alpha=0.3)
    cursor = tr.axvline(t[0], color="black", lw=1)
    if title:
        fig.suptitle(title, fontsize=10)

    def tip(angle, r):  # angle 0 = hanging down
        return [0.0, r * math.sin(angle)], [0.0, -r * math.cos(angle)]

    for k in idx:
        th = float(theta[k])
        drawn = th + exaggerate * (float(eta[k]) - th)
        ghost.set_data(*tip(float(ref[k]), 1.0))
        motor.set_data(*tip(th, 0.22))
        link.set_data(*tip(drawn, 1.0))
        clock.set_text(f"t = {t[k]:.2f} s   E = {E[k]:+.2f}°")
        cursor.set_xdata([t[k], t[k]])
        canvas.draw()
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def write_frames(frames, path: str | os.PathLike, *, fps: float = 20.0) -> Path:
    """Write RGB frames to ``path`` (.gif with Pillow, .mp4 with imageio-ffmpeg)."""
    from flexjoint._io import atomic_write_bytes

    p = check_target(path)
    fps = check_positive("fps", fps, unit="1/s")
    if p.suffix.lower() == ".gif":
        import io

        from PIL import Image

        images = []
        for f in frames:  # one palette (from the first frame) for all: fast and stable
            im = Image.fromarray(f)
            images.append(im.quantize(colors=64, method=Image.Quantize.MEDIANCUT) if not images
                          else im.quantize(palette=images[0], dither=Image.Dither.NONE))
        if not images:
            raise InvalidParameterError("no frames to write")
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(round(1000.0 / fps)), loop=0, optimize=False)
        return atomic_write_bytes(p, buf.getvalue())
    import imageio_ffmpeg

    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.part.mp4")
    writer = None
    try:
        for f in frames:
            if writer is None:
                h, w = f.shape[:2]
                writer = imageio_ffmpeg.write_frames(
                    str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                    macro_block_size=2, output_params=["-loglevel", "error"])
                writer.send(None)
            writer.send(np.ascontiguousarray(f))
        if writer is None:
            raise InvalidParameterError("no frames to write")
        writer.close()
        writer = None
        os.replace(tmp, p)
    finally:
        if writer is not None:
            writer.close()
        if tmp.exists():
            tmp.unlink()
    return p


def animate_joint(result, path: str | os.PathLike, *, fps: float = 20.0,
                  exaggerate: float = 1.0, size: tuple[int, int] = (640, 320),
                  title: str = "") -> Path:
    """Animate a single-joint run to ``path`` (.gif or .mp4); returns the path written.

    See :func:`joint_frames` for the parameters; :func:`check_target` for the errors.
    """
    check_target(path)
    return write_frames(joint_frames(result, fps=fps, exaggerate=exaggerate, size=size,
                                     title=title), path, fps=fps)


def arm_frames(t, q, theta, q_ref, lengths, *, fps: float = 20.0, exaggerate: float = 5.0,
               size: tuple[int, int] = (640, 320), title: str = ""):
    """Yield RGB frames of a planar two-link arm (stick figure + deflection traces).

    Parameters
    ----------
    t : array_like (N,)
        Times [s].
    q, theta, q_ref : array_like (N, 2)
        Link angles, motor angles (link side) and the planned link angles [rad]
        (``q1`` from +x, ``q2`` relative to link 1; gravity along −y).
    lengths : (float, float)
        Link lengths [m].
    fps, exaggerate, size, title
        As :func:`joint_frames` (the drawn links are at ``θ + k (q − θ)``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = np.asarray(t, dtype=float)
    q, theta, q_ref = (np.asarray(a, dtype=float) for a in (q, theta, q_ref))
    if q.ndim != 2 or q.shape[1] != 2:
        raise InvalidParameterError(f"arm_frames draws planar two-link arms; q has shape "
                                    f"{q.shape}, expected (N, 2)")
    fps = check_positive("fps", fps, unit="1/s")
    exaggerate = check_positive("exaggerate", exaggerate)
    l1, l2 = (check_positive("link length", v, unit="m") for v in lengths)
    times = np.arange(t[0], t[-1] + 0.5 / fps, 1.0 / fps)
    idx = np.minimum(np.searchsorted(t, times), t.size - 1)

    def fk(a):
        e = (l1 * math.cos(a[0]), l1 * math.sin(a[0]))
        return [0.0, e[0], e[0] + l2 * math.cos(a[0] + a[1])], [
            0.0, e[1], e[1] + l2 * math.sin(a[0] + a[1])]

    dpi = 80
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.05, 0.42, 0.85))
    r = 1.1 * (l1 + l2)
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    (ghost,) = ax.plot([], [], "k--", lw=1.2, label="plan q_d")
    (arm,) = ax.plot([], [], "-o", color="#ff7f0e", lw=4, ms=7,
                     label="links" + (f" (deflection × {exaggerate:g})" if exaggerate != 1
                                      else ""))
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    clock = ax.text(-0.95 * r, -0.95 * r, "", fontsize=9, va="bottom")
    tr = fig.add_axes((0.55, 0.17, 0.42, 0.68))
    d = (q - theta) * _R2D
    tr.plot(t, d[:, 0], lw=1.2, label="joint 1")
    tr.plot(t, d[:, 1], lw=1.2, label="joint 2")
    tr.legend(fontsize=7)
    tr.set_xlim(t[0], t[-1])
    tr.set_xlabel("time t [s]", fontsize=9)
    tr.set_ylabel("deflection q − θ [deg]", fontsize=9)
    tr.tick_params(labelsize=8)
    tr.grid(True, alpha=0.3)
    cursor = tr.axvline(t[0], color="black", lw=1)
    if title:
        fig.suptitle(title, fontsize=10)
    for k in idx:
        ghost.set_data(*fk(q_ref[k]))
        arm.set_data(*fk(theta[k] + exaggerate * (q[k] - theta[k])))
        clock.set_text(f"t = {t[k]:.2f} s")
        cursor.set_xdata([t[k], t[k]])
        canvas.draw()
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def animate_arm(t, q, theta, q_ref, lengths, path: str | os.PathLike, *, fps: float = 20.0,
                exaggerate: float = 5.0, size: tuple[int, int] = (640, 320),
                title: str = "") -> Path:
    """Animate a planar two-link arm run to ``path`` (.gif or .mp4); see :func:`arm_frames`."""
    check_target(path)
    return write_frames(arm_frames(t, q, theta, q_ref, lengths, fps=fps, exaggerate=exaggerate,
                                   size=size, title=title), path, fps=fps)
