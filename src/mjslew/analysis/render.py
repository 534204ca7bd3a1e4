"""Offscreen video of a MuJoCo run (OSMesa on a headless machine).

Choose the GL backend before MuJoCo is imported: :func:`ensure_gl_backend` sets
``MUJOCO_GL=osmesa`` when no backend is chosen and no display exists. The CLI calls it
first thing in ``mjslew render``.

The deflection can be magnified for visibility: the recorded hinge angles are multiplied
by K on a separate render-only ``MjData`` (physics untouched). A time/angle overlay is drawn
with Pillow. Frames are written as H.264 (yuv420p) through imageio-ffmpeg, atomically.
"""

from __future__ import annotations

import os

from mjslew.errors import GLError

__all__ = ["GLError", "ensure_gl_backend", "check_gl", "render_run", "write_video", "write_frames"]


_GL_BACKENDS = ("egl", "glfw", "osmesa")




def ensure_gl_backend() -> str:
    """Pick a GL backend for offscreen rendering if the user has not (must precede ``import mujoco``).

    Raises :class:`GLError` for a ``MUJOCO_GL`` MuJoCo does not know, and for ``glfw``
    without a display.
    """
    gl = os.environ.get("MUJOCO_GL")
    if gl is None:
        if not os.environ.get("DISPLAY"):
            os.environ["MUJOCO_GL"] = "osmesa"
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        return os.environ.get("MUJOCO_GL", "")
    if gl.lower() not in _GL_BACKENDS:
        raise GLError(f"MUJOCO_GL = {gl!r}: not a MuJoCo GL backend (one of {', '.join(_GL_BACKENDS)}); "
                      "for video without a display use MUJOCO_GL=osmesa (apt-get install libosmesa6)")
    if gl.lower() == "glfw" and not os.environ.get("DISPLAY"):
        raise GLError("MUJOCO_GL = 'glfw' needs a display and DISPLAY is not set; "
                      "use MUJOCO_GL=osmesa (apt-get install libosmesa6) or egl for offscreen video")
    return gl


def check_gl(width: int = 64, height: int = 64) -> None:
    """Create (and close) a small offscreen context now, so a broken GL setup fails before a run."""
    import warnings
    backend = os.environ.get("MUJOCO_GL", "")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # glfw warns before it fails: keep it one line
            import mujoco
            m = mujoco.MjModel.from_xml_string(
                f'<mujoco><visual><global offwidth="{max(width, 64)}" offheight="{max(height, 64)}"/>'
                '</visual><worldbody><geom size="0.1"/></worldbody></mujoco>')
            r = mujoco.Renderer(m, height=16, width=16)
            r.close()
    except Exception as e:  # noqa: BLE001 - any failure here is an environment problem
        text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        hint = ("install the OSMesa library: apt-get install libosmesa6" if backend == "osmesa"
                else "set MUJOCO_GL=osmesa and apt-get install libosmesa6 (CPU rendering, no display needed)")
        raise GLError(f"MUJOCO_GL = {backend!r}: cannot create an OpenGL context ({text}); {hint}") from None


def _render_model(chain, width, height):
    import mujoco
    spec = chain.spec.copy()
    R = chain.hb.r + chain.hb.L + chain.hb.d
    fovy = 45.0
    import math
    z = 1.12 * R / math.tan(math.radians(fovy / 2)) * max(1.0, height / width)
    spec.worldbody.add_camera(name="top", pos=[0, 0, z], xyaxes=[1, 0, 0, 0, 1, 0], fovy=fovy)
    spec.worldbody.add_light(name="top", pos=[0, 0, z], dir=[0, 0, -1],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.45, 0.45, 0.45], specular=[0.05, 0.05, 0.05])
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    return spec.compile()


def _overlay(frame, text):
    from PIL import Image, ImageDraw
    img = Image.fromarray(frame)
    draw = ImageDraw.Draw(img)
    draw.rectangle([0, 0, img.width, 18], fill=(0, 0, 0))
    draw.text((6, 3), text, fill=(255, 255, 255))
    import numpy as np
    return np.asarray(img)


def render_run(chain, traj, qpos, *, fps=30, width=640, height=480, magnify=1.0, quiet=True):
    """Yield RGB frames (height, width, 3) of a recorded MuJoCo trajectory.

    ``fps`` [1/s] frames per simulated second; ``magnify`` [-] multiplies the hinge angles
    for display only; progress (frames done, time left) on stderr unless ``quiet``.
    """
    import mujoco
    import numpy as np

    from mjslew.progress import Progress
    from mjslew.units import m_to_ft
    model = _render_model(chain, width, height)
    data = mujoco.MjData(model)
    hinge_q = np.array([model.joint(f"joint_{i}").qposadr[0] for i in range(1, chain.links + 1)])
    renderer = mujoco.Renderer(model, height=height, width=width)
    try:
        t_end = traj.t[-1]
        n_frames = int(np.floor(t_end * fps)) + 1
        pr = Progress("render", n_frames, quiet=quiet, unit="frames")
        for k in range(n_frames):
            pr.update(k)
            i = traj.at(k / fps)
            data.qpos[:] = qpos[i]
            data.qpos[hinge_q] *= magnify
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)          # camera and light poses
            renderer.update_scene(data, camera="top")
            frame = renderer.render()
            mag = f"  (deflection x{magnify:g})" if magnify != 1 else ""
            text = (f"t = {traj.t[i]:6.2f} s   theta0 = {np.degrees(traj.theta0[i]):6.1f} deg   "
                    f"hub = {np.degrees(traj.hub[i, 2]):6.1f} deg   tip = {m_to_ft(traj.tip[i]):+6.2f} ft{mag}")
            yield _overlay(frame, text)
        pr.update(n_frames)
        pr.close()
    finally:
        renderer.close()


def write_frames(frames, path, *, fps=30) -> int:
    """Encode frames as H.264 (yuv420p) into ``path`` as it is (no temporary); returns the count."""
    import imageio.v2 as imageio
    n = 0
    w = imageio.get_writer(str(path), format="FFMPEG", fps=fps, codec="libx264",
                           pixelformat="yuv420p", macro_block_size=1, quality=7)
    try:
        for f in frames:
            w.append_data(f)
            n += 1
    finally:
        w.close()
    return n


def write_video(frames, path, *, fps=30) -> int:
    """Write frames to an H.264 mp4 atomically (temporary beside it, renamed); returns the count."""
    from mjslew.io import atomic_path
    with atomic_path(path, suffix=".mp4") as tmp:
        return write_frames(frames, tmp, fps=fps)
