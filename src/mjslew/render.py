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

__all__ = ["ensure_gl_backend", "render_run", "write_video"]


def ensure_gl_backend() -> str:
    """Pick a GL backend for offscreen rendering if the user has not (must precede ``import mujoco``)."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "osmesa"
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return os.environ.get("MUJOCO_GL", "")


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


def render_run(chain, traj, qpos, *, fps=30, width=640, height=480, magnify=1.0):
    """Yield RGB frames (height, width, 3) of a recorded MuJoCo trajectory."""
    import mujoco
    import numpy as np
    from .units import m_to_ft
    model = _render_model(chain, width, height)
    data = mujoco.MjData(model)
    hinge_q = np.array([model.joint(f"joint_{i}").qposadr[0] for i in range(1, chain.links + 1)])
    renderer = mujoco.Renderer(model, height=height, width=width)
    try:
        t_end = traj.t[-1]
        n_frames = int(np.floor(t_end * fps)) + 1
        for k in range(n_frames):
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
    finally:
        renderer.close()


def write_video(frames, path, *, fps=30) -> int:
    """Write frames to an H.264 mp4 atomically; returns the frame count."""
    import imageio.v2 as imageio
    from .io import atomic_path
    n = 0
    with atomic_path(path, suffix=".mp4") as tmp:
        w = imageio.get_writer(str(tmp), format="FFMPEG", fps=fps, codec="libx264",
                               pixelformat="yuv420p", macro_block_size=1, quality=7)
        try:
            for f in frames:
                w.append_data(f)
                n += 1
        finally:
            w.close()
    return n
