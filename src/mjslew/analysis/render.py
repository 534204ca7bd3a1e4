"""Offscreen video of a run (OSMesa on a headless machine): MuJoCo beam, linear ghost, live plot.

Choose the GL backend before MuJoCo is imported: :func:`ensure_gl_backend` sets
``MUJOCO_GL=osmesa`` when no backend is chosen and no display exists. The CLI calls it
first thing in ``mjslew render``.

What a frame shows (:class:`Panel`):

* the MuJoCo chain, posed from the recorded ``qpos`` on a separate render-only ``MjData``
  (physics untouched), its hinge angles multiplied by the magnification K;
* the commanded rigid attitude theta_0(t): a thin line from the hub centre, r + L long
  (where the undeformed beam would lie);
* the linear model's beam (:class:`Ghost`), translucent, from the same run: hub motion of
  the linear trajectory plus w(s, t) = sum_j w_j(s) v_j(t) (the continuum mode shapes of
  :mod:`mjslew.model.beam` times the recorded modal coordinates), also times K;
* a HUD (label, magnification, time, angles, tip of both plants) and a small live plot of
  the tip deflection [ft]: MuJoCo solid, linear dashed, a cursor at the current time.

A vehicle chain (``[[appendages]]``, :class:`mjslew.model.vehicle.VehicleChain`) is drawn
whole: every appendage's links (each in its colour of :data:`APP_RGB`) and tip body, a
reference line per appendage, the ghost of each (:func:`ghost_from_vehicle`: the coupled
modes' shapes on that appendage times the recorded modal coordinates), a name at each tip,
every appendage's tip (``Trajectory.meta["tips_m"]``) in the HUD and the plot, the plot in the
corner the appendages sweep least.

``K`` is a number or chosen by :func:`auto_magnify` (a peak tip below 2 % of L is magnified
to appear ~10 % of L, K a 1-2-5 value). :func:`compare_frames` puts two panels side by side.
Frames are written as H.264 (yuv420p) by imageio-ffmpeg's ffmpeg, to a temporary that is checked
(exit status, container read back, frame count) before it is renamed over the target.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from mjslew.errors import GLError

__all__ = ["GLError", "ensure_gl_backend", "check_gl", "Ghost", "ghost_from_linear", "ghost_from_vehicle",
           "ghost_from_fe", "nice_125",
           "auto_magnify", "peak_tip", "Panel", "render_run", "compare_frames", "write_video",
           "write_frames", "AUTO_THRESHOLD", "AUTO_TARGET", "RenderEstimate", "estimate_render",
           "check_render", "check_video", "MAX_RENDER_FRAMES", "MAX_RENDER_S"]


_GL_BACKENDS = ("egl", "glfw", "osmesa")

# --magnify auto: a peak |tip| below AUTO_THRESHOLD L is magnified so it appears ~AUTO_TARGET L
AUTO_THRESHOLD = 0.02
AUTO_TARGET = 0.10
FRAME_MARGIN = 1.3            # half the view height / (r + L + d): room for the HUD bar
MAGNIFY_MAX = 1e4              # the largest factor accepted (explicit or automatic)

# colours (RGBA, 0..1): MuJoCo beam is the chain's orange; the linear ghost, the reference line
GHOST_RGBA = (0.35, 0.70, 1.00, 0.35)
FE_RGBA = (0.30, 0.85, 0.35, 0.45)          # the FE beam (mjslew render --fe): a green band
GHOST_RADIUS = 1.8             # ghost capsule radius / the chain's capsule radius (0.01 L)
REF_RGBA = (0.35, 0.95, 0.45, 0.90)
_MJ_RGB = (217, 140, 51)
_LIN_RGB = (110, 185, 255)
_FE_RGB = (90, 220, 100)
# a vehicle's appendages, in order (cycled): the chain's links in the render, the plot curves, the labels
APP_RGB = ((217, 140, 51), (225, 95, 200), (240, 220, 80), (110, 220, 160), (185, 145, 255), (255, 115, 105))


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


# -- magnification -------------------------------------------------------------------------

def nice_125(x: float) -> float:
    """The value of the 1-2-5 series (..., 1, 2, 5, 10, 20, ...) nearest ``x`` > 0 on a log scale."""
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"nice_125: x = {x!r} must be a finite positive number")
    e = math.floor(math.log10(x))
    cands = [m * 10.0 ** k for k in (e - 1, e, e + 1) for m in (1, 2, 5)]
    return min(cands, key=lambda c: abs(math.log10(c / x)))


def auto_magnify(peak: float, L: float, *, threshold: float = AUTO_THRESHOLD,
                 target: float = AUTO_TARGET) -> float:
    """Render magnification K [-] for a peak |tip deflection| ``peak`` [m] on a beam of length L [m].

    K = 1 when peak >= threshold L (visible as it is) or peak = 0 (nothing to show); else
    K = nice_125(target L / peak), so the deflection appears ~target L, capped at 1e4.
    """
    if not (math.isfinite(peak) and peak > 0) or peak >= threshold * L:
        return 1.0
    return min(nice_125(target * L / peak), MAGNIFY_MAX)


def peak_tip(*trajectories) -> float:
    """Largest |tip deflection| [m] over the given trajectories (None entries skipped)."""
    return max((float(np.max(np.abs(tr.tip))) for tr in trajectories if tr is not None and len(tr.t)),
               default=0.0)


# -- the linear model's beam ---------------------------------------------------------------

@dataclass(frozen=True)
class Ghost:
    """The linear model's beam (or one appendage of a vehicle) over a run, ready to draw.

    ``r`` root offset from the hub centre [m] (the hub radius of the one-beam spacecraft);
    ``s`` (P,) arc lengths from the root [m]; ``hub`` (T, 3) hub centre x, y [m] (world) and
    hub angle [rad]; ``w`` (T, P) deflection relative to the hub frame [m], along the
    appendage's normal n = J e.  ``e`` the unit root direction e = (cos alpha, sin alpha) in
    the hub frame (``(1, 0)``: the one beam); ``name`` the appendage's name ("" for the beam).
    """
    r: float
    s: np.ndarray
    hub: np.ndarray
    w: np.ndarray
    along: np.ndarray = None      # (T, P) distance along the hub axis [m], if not r + s (FE)
    e: tuple = (1.0, 0.0)         # root direction in the hub frame [-]
    name: str = ""

    def points(self, i: int, magnify: float = 1.0) -> np.ndarray:
        """(P, 2) world x, y [m] of the beam at sample i, the deflection times ``magnify``."""
        x, y, th = self.hub[i]
        c, sn = math.cos(th), math.sin(th)
        px = self.r + self.s if self.along is None else self.along[i]
        py = magnify * self.w[i]
        if self.e != (1.0, 0.0):                  # an appendage at alpha: into the hub frame first
            ex, ey = self.e
            px, py = ex * px - ey * py, ey * px + ex * py
        return np.column_stack([x + c * px - sn * py, y + sn * px + c * py])


def ghost_from_linear(traj, modes, r: float, n_points: int = 32) -> Ghost:
    """The :class:`Ghost` of a linear trajectory recorded with its state (``keep_state``).

    Parameters
    ----------
    traj : mjslew.trajectory.Trajectory
        Linear-plant trajectory with ``state`` (T, 6 + 2N).
    modes : mjslew.model.beam.ModeSet
        The N elastic modes of that model (``Quasimodal.modes``): w_j(s) per unit v_j [m].
    r : float
        Hub radius [m] (the beam root is at r in the hub frame).
    n_points : int
        Stations along the beam, root to tip inclusive.
    """
    if traj.state is None:
        raise ValueError("ghost_from_linear: the trajectory has no state (fly the linear plant with keep_state)")
    N = modes.N
    if traj.state.shape[1] != 6 + 2 * N:
        raise ValueError(f"ghost_from_linear: state has {traj.state.shape[1]} columns, "
                         f"expected 6 + 2N = {6 + 2 * N} for N = {N} modes")
    L = modes.fe.hb.L
    s = np.linspace(0.0, L, n_points)
    w = traj.state[:, 6:6 + N] @ modes.w(s).T          # w(s, t) = sum_j w_j(s) v_j(t)
    return Ghost(r=float(r), s=s, hub=np.asarray(traj.hub, dtype=float), w=w)


def ghost_from_vehicle(traj, modes, n_points: int = 32) -> tuple:
    """One :class:`Ghost` per appendage of a vehicle's linear trajectory (``keep_state``).

    w_a(s, t) = sum_j w_aj(s) v_j(t): the coupled modes' shapes on appendage a
    (:meth:`mjslew.model.vehicle.VehicleModes.w`) times the recorded modal coordinates
    v = x[6:6 + N]; at s = L_a this is the linear plant's own ``meta["tips_m"][name]``.

    Parameters
    ----------
    traj : mjslew.trajectory.Trajectory
        Linear-plant trajectory of a vehicle with ``state`` (T, 6 + 2N).
    modes : mjslew.model.vehicle.VehicleModes
        The N elastic modes of that model (``VehicleQuasimodal.modes``) [m kg^-1/2].
    n_points : int
        Stations along each appendage, root to tip inclusive.

    Returns
    -------
    tuple of Ghost
        In appendage order, each with its root offset r_a [m], root direction e_a and name.
    """
    if traj.state is None:
        raise ValueError("ghost_from_vehicle: the trajectory has no state (fly the linear plant with keep_state)")
    N = modes.N
    if traj.state.shape[1] != 6 + 2 * N:
        raise ValueError(f"ghost_from_vehicle: state has {traj.state.shape[1]} columns, "
                         f"expected 6 + 2N = {6 + 2 * N} for N = {N} modes")
    v = traj.state[:, 6:6 + N]
    hub = np.asarray(traj.hub, dtype=float)
    out = []
    for a, app in enumerate(modes.fe.vehicle.appendages):
        s = np.linspace(0.0, app.length, n_points)
        e = tuple(float(c) for c in app.direction)
        out.append(Ghost(r=float(app.radius), s=s, hub=hub, w=v @ modes.w(a, s).T, e=e, name=app.name))
    return tuple(out)


def ghost_from_fe(traj, r: float) -> Ghost:
    """The :class:`Ghost` of an FE trajectory recorded with its nodes (``keep_qpos``): the
    nodes' true positions in the hub frame (no small-deflection assumption), the lateral part
    magnified for display like the chain's hinge angles.

    Parameters
    ----------
    traj : mjslew.trajectory.Trajectory
        FE trajectory with ``state`` (T, nodes, 2) [m].
    r : float
        Hub radius [m] (the beam root).
    """
    if traj.state is None or traj.state.ndim != 3:
        raise ValueError("ghost_from_fe: the FE trajectory has no node positions (fly it with keep_qpos)")
    along, w = traj.state[:, :, 0], traj.state[:, :, 1]
    return Ghost(r=float(r), s=along[0] - r, hub=np.asarray(traj.hub, dtype=float), w=w, along=along)


# -- frames --------------------------------------------------------------------------------

def _lighter(rgb) -> tuple:
    """An appendage's colour half way to white: its linear (dashed) curve, visible on the solid one."""
    return tuple(int(round(0.5 * c + 127.5)) for c in rgb)


def _is_vehicle(chain) -> bool:
    """A vehicle chain (:class:`mjslew.model.vehicle.VehicleChain`) rather than the one-beam Chain."""
    return hasattr(chain, "vehicle")


def _reach(chain) -> float:
    """Radius [m] about the world origin (the undeformed mass centre) that holds the spacecraft."""
    if not _is_vehicle(chain):
        return chain.hb.r + chain.hb.L + chain.hb.d
    from mjslew.model.vehicle import mass_properties
    v = chain.vehicle
    c = float(np.hypot(*mass_properties(v).c))
    return max(max(a.radius + a.length for a in v.appendages), v.hub.radius) + c


def _render_model(chain, width, height):
    import mujoco
    spec = chain.spec.copy()
    R = _reach(chain)
    fovy = 45.0
    z = FRAME_MARGIN * R / math.tan(math.radians(fovy / 2)) * max(1.0, height / width)
    spec.worldbody.add_camera(name="top", pos=[0, 0, z], xyaxes=[1, 0, 0, 0, 1, 0], fovy=fovy)
    spec.worldbody.add_light(name="top", pos=[0, 0, z], dir=[0, 0, -1],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             diffuse=[0.45, 0.45, 0.45], specular=[0.05, 0.05, 0.05])
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.global_.offwidth = max(width, 640)
    spec.visual.global_.offheight = max(height, 480)
    m = spec.compile()
    if _is_vehicle(chain):             # render-only: each appendage's links in its own colour
        for a, app in enumerate(chain.vehicle.appendages):
            rgba = [c / 255 for c in APP_RGB[a % len(APP_RGB)]] + [1.0]
            for g in range(m.ngeom):
                body = m.body(int(m.geom_bodyid[g])).name
                if m.geom(g).name != f"{app.name}_tipmass" and (
                        body == f"{app.name}_root" or body.startswith(f"{app.name}_link_")):
                    m.geom_rgba[g] = rgba
    return m


def _font(size):
    from PIL import ImageFont
    try:
        return ImageFont.load_default(size=size)
    except TypeError:                                # Pillow < 10.1: the fixed bitmap font
        return ImageFont.load_default()


def _add_connector(scene, kind, width, a, b, rgba) -> bool:
    """Append one connector geom (capsule or line) to an mjvScene; False when the scene is full."""
    import mujoco
    if scene.ngeom >= scene.maxgeom:
        return False
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(g, kind, width, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    scene.ngeom += 1
    return True


class _TipPlot:
    """The live tip plot: a static image of both curves, a cursor drawn per frame."""

    def __init__(self, t, tips, width, height, font, ymax_m=None):
        from PIL import Image, ImageDraw
        from mjslew.units import m_to_ft
        self.w, self.h = width, height
        self.t0, self.t1 = float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0
        img = Image.new("RGBA", (width, height), (16, 16, 24, 200))
        d = ImageDraw.Draw(img)
        series = [(m_to_ft(np.asarray(y, float)), style) for y, style in tips if y is not None]
        ymax = max((float(np.max(np.abs(y))) for y, _ in series), default=0.0)
        if ymax_m is not None:
            ymax = m_to_ft(float(ymax_m))
        self.ymax = ymax if ymax > 0 else 1.0
        fs = getattr(font, "size", 10)
        th = fs + 2 if height >= 3 * (fs + 2) + 8 else 0     # text rows above and below, if room
        pad = 2
        self.x0, self.x1 = pad, width - 1 - pad
        self.y0, self.y1 = pad + th, height - 1 - pad - th
        d.line([(self.x0, self._py(0.0)), (self.x1, self._py(0.0))], fill=(90, 90, 100, 255))
        cols = np.arange(self.x0, self.x1 + 1)
        tc = self.t0 + (cols - self.x0) / max(self.x1 - self.x0, 1) * (self.t1 - self.t0)
        for y, (rgb, dashed, *_) in series:
            yc = np.interp(tc, t, y)
            pts = [(float(c), self._py(v)) for c, v in zip(cols, yc)]
            if not dashed:
                d.line(pts, fill=rgb + (255,), width=1)
            else:
                for j in range(len(pts) - 1):
                    if (j // 3) % 2 == 0:
                        d.line([pts[j], pts[j + 1]], fill=rgb + (255,), width=1)
        if th:
            d.text((pad + 1, pad), f"tip [ft], max |tip| {self.ymax:.3g} ft", fill=(220, 220, 220, 255), font=font)
            xl = pad + 1
            legend = [(lab[0], rgb) for _, (rgb, _, *lab) in series if lab and lab[0]]   # labelled: a vehicle
            if legend:
                legend.append(("solid MuJoCo, dashed linear", (200, 200, 200)))
            else:
                legend = [("linear (dashed)" if dashed else ("FE" if rgb == _FE_RGB else "MuJoCo"), rgb)
                          for _, (rgb, dashed, *_) in series]
            for text, rgb in legend:
                d.text((xl, height - 1 - pad - fs), text, fill=rgb + (255,), font=font)
                xl += d.textlength(text, font=font) + 8
        self.img = img

    def _py(self, v):
        return self.y0 + (1.0 - (v / (1.1 * self.ymax) + 1.0) / 2.0) * (self.y1 - self.y0)

    def draw(self, t):
        """The plot (RGBA image) with the cursor at time t [s]."""
        from PIL import ImageDraw
        img = self.img.copy()
        f = min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0)
        x = self.x0 + f * (self.x1 - self.x0)
        ImageDraw.Draw(img).line([(x, self.y0), (x, self.y1)], fill=(255, 255, 255, 230), width=1)
        return img


class Panel:
    """Frames of one run: MuJoCo chain, reference line, linear ghost, HUD and tip plot.

    A vehicle chain (:class:`mjslew.model.vehicle.VehicleChain`) is drawn whole: every
    appendage's links (each in its colour of :data:`APP_RGB`) and tip body, a reference line
    per appendage at theta_0 + alpha_a (r_a + L_a long), the ghost of every appendage, a name
    label at each tip, and every appendage's tip (``Trajectory.meta["tips_m"]``) in the HUD
    and the plot (one colour per appendage: MuJoCo solid, linear dashed in a lighter tint).

    Parameters
    ----------
    chain : mjslew.model.mjcf.Chain or mjslew.model.vehicle.VehicleChain
        The MuJoCo chain that flew (``RunResult.chain``).
    traj : Trajectory
        The MuJoCo trajectory; ``qpos`` its joint positions per sample.
    width, height : int
        Pixels.
    magnify : float
        Render-only deflection factor K [-] (MuJoCo hinge angles and ghost deflection).
    ghost : Ghost or sequence of Ghost, optional
        The linear model's beam, or one per appendage (:func:`ghost_from_vehicle`), drawn
        translucent when given.
    linear : Trajectory, optional
        The linear trajectory: its tip(s) in the HUD and, dashed, in the plot.
    label : str
        First HUD line (scenario, maneuver, controller).
    reference, plot : bool
        Draw the theta_0 reference line(s); the live tip plot.
    plot_scale : float, optional
        Half-range of the plot's tip axis [m] (/1.1); default the largest |tip| of this run
        (side by side, give both panels the same).

    After each :meth:`frame`, ``drawn`` holds the overlay geometry just added to the scene, in
    float64 world coordinates [m]: ``{"ghost": {name: (P, 2)}, "reference": {name: (2, 2)},
    "fe": (P, 2) or None}`` (name "" for the one beam).
    """

    def __init__(self, chain, traj, qpos, *, width=640, height=480, magnify=1.0, ghost=None,
                 linear=None, label="", reference=True, plot=True, plot_scale=None, fe=None, fe_ghost=None):
        import mujoco
        self.chain, self.traj, self.qpos = chain, traj, qpos
        self.width, self.height, self.magnify = width, height, float(magnify)
        self.ghosts = () if ghost is None else ((ghost,) if isinstance(ghost, Ghost) else tuple(ghost))
        self.ghost = self.ghosts[0] if self.ghosts else None
        self.linear, self.label, self.reference = linear, label, reference
        self.fe, self.fe_ghost = fe, fe_ghost
        self.vehicle = chain.vehicle if _is_vehicle(chain) else None
        self.model = _render_model(chain, width, height)
        self.data = mujoco.MjData(self.model)
        if self.vehicle is None:
            names = [f"joint_{i}" for i in range(1, chain.links + 1)]
            self.vis_r = 0.01 * chain.hb.L             # the chain's capsule radius (mjcf)
            # (name, root offset r [m], root direction e, length L [m]) of the reference line
            self.arms = (("", chain.hb.r, (1.0, 0.0), chain.hb.L),)
        else:
            apps = self.vehicle.appendages
            names = [f"{a.name}_joint_{i}" for a in apps for i in range(1, chain.links + 1)]
            self.vis_r = 0.01 * max(a.length for a in apps)      # vehicle.build_chain's capsule radius
            self.arms = tuple((a.name, a.radius, tuple(float(c) for c in a.direction), a.length) for a in apps)
        self.hinge_q = np.array([self.model.joint(n).qposadr[0] for n in names])
        self.hub_id = self.model.body("hub").id
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.fs = max(8, round(height / 38))
        self.font = _font(self.fs)
        self.bar = (2 if self.vehicle is None else 3) * (self.fs + 3) + 2
        # every appendage's tip [m] per sample (a vehicle), name -> (T,)
        self.tips_mj = self._tips(traj)
        self.tips_lin = self._tips(linear)
        self.plot = None
        if plot:
            pw, ph = max(24, int(0.38 * width)), max(16, int(0.28 * height))
            if self.vehicle is None:
                series = [(traj.tip, (_MJ_RGB, False)),
                          (None if linear is None else linear.tip, (_LIN_RGB, True)),
                          (None if fe is None else fe.tip, (_FE_RGB, False))]
            else:
                series = []
                for a, (name, *_) in enumerate(self.arms):
                    rgb = APP_RGB[a % len(APP_RGB)]
                    series.append((self.tips_mj.get(name), (rgb, False, name)))
                    series.append((self.tips_lin.get(name), (_lighter(rgb), True, "")))
            self.plot = _TipPlot(traj.t, series, pw, ph, self.font, ymax_m=plot_scale)
        cam = self.model.cam("top")
        # pixels per metre in the z = 0 plane of the top camera (vertical field of view fovy)
        self.px_per_m = (height / 2) / (float(cam.pos[2]) * math.tan(math.radians(float(cam.fovy[0]) / 2)))
        if plot:
            theta_f = float(traj.theta0[-1]) if len(traj.theta0) else 0.0
            if self.vehicle is None:
                # bottom-left, clear of a positive slew's sweep; top-left (under the HUD) for a negative one
                self.plot_xy = (3, height - ph - 3) if theta_f >= 0 else (3, self.bar + 3)
            else:
                self.plot_xy = self._clear_corner(pw, ph)
        self.ngeom = 0                                  # scene geoms of the last frame
        self.drawn = {"ghost": {}, "reference": {}, "fe": None}

    def _clear_corner(self, pw, ph) -> tuple:
        """The plot's corner (left, top) [px] that the appendages' undeformed sweep crosses
        least (ties: bottom-left, top-left, bottom-right, top-right)."""
        tr = self.traj
        idx = np.unique(np.linspace(0, len(tr.t) - 1, 41).round().astype(int))
        pts = []
        for _, r, (ex, ey), L in self.arms:
            u = r + np.linspace(0.0, L, 12)
            for i in idx:
                x, y, th = tr.hub[i]
                c, sn = math.cos(th), math.sin(th)
                dx, dy = c * ex - sn * ey, sn * ex + c * ey
                pts.append(np.column_stack([x + u * dx, y + u * dy]))
        px = self.pixel(np.concatenate(pts))
        W, H = self.width, self.height
        corners = [(3, H - ph - 3), (3, self.bar + 3), (W - pw - 3, H - ph - 3), (W - pw - 3, self.bar + 3)]

        def hits(xy):
            x0, y0 = xy
            return int(np.sum((px[:, 0] >= x0) & (px[:, 0] <= x0 + pw) & (px[:, 1] >= y0) & (px[:, 1] <= y0 + ph)))
        return min(corners, key=hits)

    def _tips(self, tr) -> dict:
        """A vehicle trajectory's ``meta["tips_m"]`` as arrays [m] (empty for the one beam or None)."""
        if self.vehicle is None or tr is None:
            return {}
        return {k: np.asarray(v, dtype=float) for k, v in (tr.meta.get("tips_m") or {}).items()}

    @property
    def t_end(self) -> float:
        """Last sample time [s]."""
        return float(self.traj.t[-1])

    def n_frames(self, fps: float) -> int:
        """Frames at ``fps`` [1/s] from t = 0 to the last sample, both included."""
        return int(np.floor(self.t_end * fps + 1e-9)) + 1

    def pixel(self, xy) -> np.ndarray:
        """(K, 2) pixel (column, row) of world points ``xy`` (K, 2) [m] in the z = 0 plane."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return np.column_stack([self.width / 2 + xy[:, 0] * self.px_per_m,
                                self.height / 2 - xy[:, 1] * self.px_per_m])

    def frame(self, t: float) -> np.ndarray:
        """The RGB frame (height, width, 3) at time t [s] (the nearest sample; the last after the end)."""
        import mujoco
        tr, K = self.traj, self.magnify
        i = tr.at(t)
        d, m = self.data, self.model
        d.qpos[:] = self.qpos[i]
        d.qpos[self.hinge_q] *= K
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)                     # camera and light poses
        self.renderer.update_scene(d, camera="top")
        scene = self.renderer.scene
        vr = self.vis_r
        drawn = {"ghost": {}, "reference": {}, "fe": None}
        if self.reference:
            hx, hy = d.xpos[self.hub_id][:2]
            th = float(tr.theta0[i])
            c, sn = math.cos(th), math.sin(th)
            for name, r, (ex, ey), L in self.arms:
                ell = r + L
                ux, uy = (c, sn) if (ex, ey) == (1.0, 0.0) else (c * ex - sn * ey, sn * ex + c * ey)
                end = [hx + ell * ux, hy + ell * uy]
                _add_connector(scene, mujoco.mjtGeom.mjGEOM_LINE, max(1.0, self.width / 320),
                               [hx, hy, 3 * vr], [end[0], end[1], 3 * vr], REF_RGBA)
                drawn["reference"][name] = np.array([[hx, hy], end], dtype=float)
        for g in self.ghosts:
            P = g.points(min(i, len(g.hub) - 1), K)
            for a, b in zip(P[:-1], P[1:]):          # a wider band just below the solid beam
                _add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, GHOST_RADIUS * vr,
                               [a[0], a[1], -2 * vr], [b[0], b[1], -2 * vr], GHOST_RGBA)
            drawn["ghost"][g.name] = P
        if self.fe_ghost is not None:
            P = self.fe_ghost.points(min(i, len(self.fe_ghost.hub) - 1), K)
            for a, b in zip(P[:-1], P[1:]):          # a band above the ghost, below the chain
                _add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, 1.4 * vr,
                               [a[0], a[1], -1 * vr], [b[0], b[1], -1 * vr], FE_RGBA)
            drawn["fe"] = P
        self.ngeom = scene.ngeom
        self.drawn = drawn
        return self._decorate(self.renderer.render(), i, t)

    def _decorate(self, frame, i, t):
        from PIL import Image, ImageDraw
        from mjslew.units import m_to_ft
        tr = self.traj
        img = Image.fromarray(frame).convert("RGBA")
        if self.plot is not None:
            img.alpha_composite(self.plot.draw(min(t, self.t_end)), dest=self.plot_xy)
        draw = ImageDraw.Draw(img)
        if self.vehicle is not None:
            self._tip_labels(draw)
        draw.rectangle([0, 0, img.width, self.bar], fill=(0, 0, 0, 255))
        mag = f"deflection x{self.magnify:g}" if self.magnify != 1 else "deflection x1 (true scale)"
        line1 = f"{self.label}   {mag}" if self.label else mag
        head = (f"t = {tr.t[i]:6.2f} s   theta0 = {np.degrees(tr.theta0[i]):6.1f} deg   "
                f"hub = {np.degrees(tr.hub[i, 2]):6.1f} deg")
        white = (255, 255, 255, 255)
        draw.text((4, 2), line1, fill=white, font=self.font)
        if self.vehicle is None:
            lin = "" if self.linear is None else f"  linear {m_to_ft(self.linear.tip[i]):+.3f}"
            if self.fe is not None:
                lin += f"  FE {m_to_ft(self.fe.tip[min(i, len(self.fe.tip) - 1)]):+.3f}"
            line2 = f"{head}   tip [ft]: MuJoCo {m_to_ft(tr.tip[i]):+.3f}{lin}"
            draw.text((4, 2 + self.fs + 3), line2, fill=white, font=self.font)
        else:                                     # a third row: every appendage's tip, in its colour
            draw.text((4, 2 + self.fs + 3), head, fill=white, font=self.font)
            x = 4
            y = 2 + 2 * (self.fs + 3)
            draw.text((x, y), "tip [ft]:", fill=white, font=self.font)
            x += draw.textlength("tip [ft]: ", font=self.font)
            for a, (name, *_) in enumerate(self.arms):
                text = f"{name} MuJoCo {m_to_ft(self.tips_mj[name][i]):+.3f}" if name in self.tips_mj else name
                if name in self.tips_lin:
                    text += f" linear {m_to_ft(self.tips_lin[name][min(i, len(self.tips_lin[name]) - 1)]):+.3f}"
                draw.text((x, y), text, fill=APP_RGB[a % len(APP_RGB)] + (255,), font=self.font)
                x += draw.textlength(text + "   ", font=self.font)
        return np.asarray(img.convert("RGB"))

    def _tip_labels(self, draw) -> None:
        """Each appendage's name beside its MuJoCo tip, in the appendage's colour."""
        d, m = self.data, self.model
        for a, (name, *_) in enumerate(self.arms):
            tip = d.site_xpos[m.site(f"{name}_tip").id][:2]
            root = d.xpos[m.body(f"{name}_root").id][:2]
            u = tip - root
            u = u / max(float(np.hypot(*u)), 1e-12)
            col, row = self.pixel(tip)[0] + np.array([u[0], -u[1]]) * (self.fs + 2)
            tw = draw.textlength(name, font=self.font)
            draw.text((col - tw / 2, row - self.fs / 2), name, fill=APP_RGB[a % len(APP_RGB)] + (255,),
                      font=self.font)

    def close(self) -> None:
        """Release the GL context."""
        self.renderer.close()


def render_run(chain, traj, qpos, *, fps=30, width=640, height=480, magnify=1.0, quiet=True,
               ghost=None, linear=None, label="", reference=True, plot=True):
    """Yield RGB frames (height, width, 3) of a recorded MuJoCo trajectory (a :class:`Panel`).

    ``fps`` [1/s] frames per simulated second; ``magnify`` [-] multiplies the deflection for
    display only; ``ghost``/``linear`` add the linear model's beam and tip; progress (frames
    done, time left) on stderr unless ``quiet``.
    """
    from mjslew.progress import Progress
    p = Panel(chain, traj, qpos, width=width, height=height, magnify=magnify, ghost=ghost,
              linear=linear, label=label, reference=reference, plot=plot)
    try:
        n = p.n_frames(fps)
        pr = Progress("render", n, quiet=quiet, unit="frames")
        for k in range(n):
            pr.update(k)
            yield p.frame(k / fps)
        pr.update(n)
        pr.close()
    finally:
        p.close()


def compare_frames(panels, *, fps=30, quiet=True):
    """Yield frames of several :class:`Panel` side by side (height, sum of widths, 3).

    The video lasts as long as the longest run; a shorter one holds its last frame. The
    panels are closed at the end.
    """
    from mjslew.progress import Progress
    try:
        n = max(p.n_frames(fps) for p in panels)
        pr = Progress("render", n, quiet=quiet, unit="frames")
        for k in range(n):
            pr.update(k)
            t = k / fps
            yield np.hstack([p.frame(min(t, p.t_end)) for p in panels])
        pr.update(n)
        pr.close()
    finally:
        for p in panels:
            p.close()


# -- estimate before rendering ---------------------------------------------------------------

MAX_RENDER_FRAMES = 108_000     # one hour of video at 30 fps
MAX_RENDER_S = 3600.0           # estimated wall time of the frames and their encoding [s]
# cost model, measured on the 2-core OSMesa build machine (paper-fig2, 21 frames per size,
# 160x120 .. 2048x1536): per frame and panel 20-45 ms of scene + ~30-45 ns per pixel to render
# and ~20 ns per pixel to encode (libx264 CRF 15) plus ~2 ns to read back; rounded up
RENDER_FRAME_S = 0.035          # fixed cost of a frame per panel [s]
RENDER_PIXEL_S = 45e-9          # drawing cost per pixel [s]
ENCODE_PIXEL_S = 25e-9          # encoding + read-back cost per pixel [s]
VIDEO_BYTES_PER_PIXEL_MIN = 0.002   # H.264 size per pixel and frame, smallest measured (2048x1536)


@dataclass(frozen=True)
class RenderEstimate:
    """What a render will cost, known before anything is simulated.

    ``frames`` video frames; ``width`` x ``height`` pixels of the whole video (all panels side
    by side); ``raw_bytes`` [bytes] the RGB frames piped to ffmpeg; ``seconds`` [s] the
    estimated wall time (drawing + encoding, not the simulation); ``video_bytes_min`` [bytes]
    a lower bound of the mp4's size.
    """
    frames: int
    width: int
    height: int
    panels: int
    raw_bytes: int
    seconds: float
    video_bytes_min: int

    def describe(self) -> str:
        """``"697204 frames of 4096x4096 (1 panel): ~35.1 TB of raw RGB, ~9.76 days to render"``."""
        return (f"{self.frames} frames of {self.width}x{self.height} ({self.panels} panel"
                f"{'s' if self.panels > 1 else ''}): ~{_bytes(self.raw_bytes)} of raw RGB, "
                f"~{_duration(self.seconds)} to render")


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB", "EB"):
        if n < 1000 or unit == "EB":
            return f"{n:.3g} {unit}"
        n /= 1000


def _duration(t: float) -> str:
    for unit, sec in (("days", 86400), ("h", 3600), ("min", 60)):
        if t >= sec:
            return f"{t / sec:.3g} {unit}"
    return f"{t:.2g} s"


def estimate_render(duration: float, fps: float, width: int, height: int, panels: int = 1) -> RenderEstimate:
    """Frames, bytes and wall time of a render, from the run's duration alone.

    Parameters
    ----------
    duration : float
        Simulated time covered [s] (t_f + maneuver.post_s; the longest side of a comparison).
    fps : float
        Frames per simulated second [1/s]; frames = floor(duration fps) + 1 (both ends drawn).
    width, height : int
        Pixels of one panel.
    panels : int
        Panels side by side (2 for ``--compare``).

    Returns
    -------
    RenderEstimate
        With the cost model of :data:`RENDER_FRAME_S`, :data:`RENDER_PIXEL_S` and
        :data:`ENCODE_PIXEL_S` (measured; rounded up).
    """
    frames = int(math.floor(duration * fps + 1e-9)) + 1
    px = int(width) * int(height) * int(panels)
    secs = frames * (panels * RENDER_FRAME_S + px * (RENDER_PIXEL_S + ENCODE_PIXEL_S))
    return RenderEstimate(frames=frames, width=int(width) * int(panels), height=int(height), panels=int(panels),
                          raw_bytes=3 * px * frames, seconds=secs,
                          video_bytes_min=int(VIDEO_BYTES_PER_PIXEL_MIN * px * frames))


def check_render(est: RenderEstimate, out, *, force: bool = False) -> None:
    """Refuse a render over the limits, in one line with its estimate (before simulating).

    Limits: :data:`MAX_RENDER_FRAMES` frames, :data:`MAX_RENDER_S` of estimated wall time,
    and the video's lower-bound size within the free space of the folder of ``out``.
    ``force`` lifts them all.

    Raises
    ------
    mjslew.errors.ResourceError
        Naming the estimate, the limit exceeded and what lowers it (exit code 2).
    """
    import shutil
    from pathlib import Path

    from mjslew.errors import ResourceError
    if force:
        return
    why = []
    if est.frames > MAX_RENDER_FRAMES:
        why.append(f"more than {MAX_RENDER_FRAMES} frames (1 h of video at 30 fps)")
    if est.seconds > MAX_RENDER_S:
        why.append(f"over the {_duration(MAX_RENDER_S)} limit of estimated rendering")
    folder = Path(out).resolve().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    if free is not None and est.video_bytes_min > free:
        why.append(f"the video (at least ~{_bytes(est.video_bytes_min)}) does not fit in the "
                   f"{_bytes(free)} free at {str(folder)!r}")
    if why:
        raise ResourceError(f"render: {est.describe()}: {'; '.join(why)}; lower --fps, --width/--height "
                            "or maneuver.post_s, or give --force")


def _ffmpeg_failure(rc: int, err: bytes) -> str:
    """ffmpeg's own reason (its last message line) or how it ended."""
    lines = [ln.strip() for ln in err.decode("utf-8", "replace").splitlines() if ln.strip()]
    if rc < 0:
        import signal
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            name = f"signal {-rc}"
        why = {"SIGXFSZ": "file size limit exceeded", "SIGKILL": "killed"}.get(name, "")
        return f"ffmpeg was stopped by {name}" + (f" ({why})" if why else "")
    import re
    lines = [re.sub(r"^(\[[^\]]*\]\s*)+", "", ln) for ln in lines]       # "[out#0/mp4 @ 0x...] "
    for key in ("No space left", "File too large", "Read-only", "Permission denied", "Is a directory",
                "Disk quota"):
        for ln in reversed(lines):
            if key in ln:
                return f"ffmpeg: {ln}"
    return f"ffmpeg exited with status {rc}" + (f": {lines[-1]}" if lines else "")


def write_frames(frames, path, *, fps=30, name=None, verify=True) -> int:
    """Encode frames as H.264 (yuv420p, CRF 15) into ``path`` as it is (no temporary); returns the count.

    ffmpeg (imageio-ffmpeg's binary) reads the raw RGB frames on a pipe.  The file is accepted
    only when ffmpeg exits with status 0 and (``verify``) the written container can be read
    back and holds exactly the frames sent (ffmpeg decodes it: ~1-3 % of the encoding time).

    Parameters
    ----------
    frames : iterable of numpy.ndarray
        RGB frames (height, width, 3) uint8, all of one size.
    path : str or os.PathLike
        The file ffmpeg writes (an ``.mp4`` container is forced whatever its name).
    fps : float
        Frames per second [1/s] of the video.
    name : str or os.PathLike, optional
        The path named in errors (the final file, when ``path`` is its temporary).
    verify : bool
        Read the container back and check the frame count.

    Raises
    ------
    mjslew.errors.WriteError
        ffmpeg failed (disk full, file-size limit, ...: its reason), the file cannot be read
        back, or it holds another number of frames.
    ValueError
        No frames, or frames of different sizes.
    """
    import subprocess
    import threading
    from fractions import Fraction

    import imageio_ffmpeg
    from mjslew.errors import WriteError
    name = str(path if name is None else name)
    it = iter(frames)
    try:
        first = np.ascontiguousarray(next(it), dtype=np.uint8)
    except StopIteration:
        raise ValueError("write_frames: no frames") from None
    h, w = first.shape[:2]
    rate = str(Fraction(fps).limit_denominator())
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-hide_banner", "-loglevel", "error",
           "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}", "-pix_fmt", "rgb24", "-r", rate,
           "-i", "-", "-an", "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", "15", "-f", "mp4",
           str(path)]
    # in this process's group: a kill of the group (Ctrl-C, SIGTERM, SIGKILL) reaches ffmpeg too;
    # killed alone, this process closes ffmpeg's stdin and ffmpeg ends at that end of input
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = bytearray()

    def drain():
        for chunk in iter(lambda: p.stderr.read(4096), b""):
            err.extend(chunk)
            del err[:-65536]                             # keep the end: ffmpeg's last words
    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    n = 0
    ok = False
    try:
        frame = first
        while frame is not None:
            if frame.shape != first.shape:
                raise ValueError(f"write_frames: frame {n} is {frame.shape}, the first was {first.shape}")
            try:
                p.stdin.write(memoryview(frame).cast("B"))
            except BrokenPipeError:                      # ffmpeg stopped: its status says why
                break
            n += 1
            nxt = next(it, None)
            frame = None if nxt is None else np.ascontiguousarray(nxt, dtype=np.uint8)
        try:
            p.stdin.close()
        except BrokenPipeError:
            pass
        rc = p.wait()
        reader.join(timeout=10)
        ok = True
    finally:
        if not ok:                                       # an error or interrupt while encoding
            p.kill()
            p.wait()
    if rc != 0:
        raise WriteError(name, _ffmpeg_failure(rc, bytes(err)))
    if verify:
        check_video(path, n, name=name)
    return n


def check_video(path, frames: int, *, name=None) -> None:
    """Check that the video at ``path`` can be read back (ffmpeg decodes it) and holds ``frames`` frames.

    Raises
    ------
    mjslew.errors.WriteError
        Naming ``name`` (default ``path``): the container cannot be read, or the count differs.
    """
    import imageio_ffmpeg
    from mjslew.errors import WriteError
    name = str(path if name is None else name)
    try:
        got, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (RuntimeError, OSError) as e:
        last = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        raise WriteError(name, "the encoded video cannot be read back"
                         + (f" ({last[-1]})" if last else "")) from None
    if got != frames:
        raise WriteError(name, f"the encoded video holds {got} frames, {frames} were rendered")


def write_video(frames, path, *, fps=30) -> int:
    """Write frames to an H.264 mp4 atomically; returns the count.

    The video goes to a temporary beside ``path`` (``.mjslew-tmp-*``, see :mod:`mjslew.io`),
    is checked (:func:`write_frames`: ffmpeg's exit status, the container read back, the
    frame count) and only then renamed over ``path``.  On any failure ``path`` keeps the
    previous video and the temporary is removed; the failure is a
    :class:`~mjslew.errors.WriteError` naming ``path`` (exit code 4 from the CLI).
    """
    from mjslew.io import atomic_path
    with atomic_path(path, suffix=".mp4") as tmp:
        return write_frames(frames, tmp, fps=fps, name=path)
