"""``mjslew render`` of a vehicle (``[[appendages]]``): every appendage's chain, tip body and
linear ghost drawn, every appendage's tip in the HUD and the plot, the videos of the built-ins.

Real OSMesa renders (tests/conftest.py sets MUJOCO_GL before MuJoCo is imported), small frames
and few fps; the slews are shortened to 30 deg with no coast (t_f = 2 sqrt(theta_f / c) = 3.24 s
at c = 0.2 rad/s^2).
"""
import math

import numpy as np
import pytest

from mjslew import scenario
from mjslew.analysis import render as rd
from mjslew.cli import main

SHORT = ["maneuver.angle_deg=30", "maneuver.post_s=0"]
# asymmetric with its second appendage turned to 120 deg and rooted off the rim (0.65 m, the hub
# radius is 0.5 m): unequal stepped appendages, a mass centre off the hub centre, and
# appendages off one line (the ghost's rotation by alpha_a and the linear plant's Coriolis
# coupling G_ee both matter)
SKEW = SHORT + ["appendages.mx.angle_deg=120", "appendages.mx.radius=0.65"]


def _fly(name, sets):
    from mjslew.plants import vehicle_quasimodal
    from mjslew.run import run
    s = scenario.load(name, sets)
    res = run(s, ("linear", "mujoco"), keep_qpos=True)
    ghosts = rd.ghost_from_vehicle(res.trajectories["linear"], vehicle_quasimodal(s).modes)
    return s, res, ghosts


@pytest.fixture(scope="module")
def skew():
    return _fly("asymmetric", SKEW)


@pytest.fixture(scope="module")
def asym():
    return _fly("asymmetric", SHORT)


def _normal(th):
    return np.array([-math.sin(th), math.cos(th)])


# -- the ghost of each appendage: its drawn tip is the linear model's recorded tip ---------------

@pytest.mark.parametrize("which", ["asym", "skew"])
def test_drawn_ghost_tip_is_the_recorded_linear_tip(request, which):
    s, res, ghosts = request.getfixturevalue(which)
    mj, lin = res.trajectories["mujoco"], res.trajectories["linear"]
    apps = s.vehicle.appendages
    assert [g.name for g in ghosts] == [a.name for a in apps]
    tips = {k: np.asarray(v) for k, v in lin.meta["tips_m"].items()}
    K = 7.0
    p = rd.Panel(res.chain, mj, res.qpos, width=64, height=48, magnify=K, ghost=ghosts, linear=lin, plot=False)
    try:
        n_seg = sum(len(g.s) - 1 for g in ghosts)
        none = rd.Panel(res.chain, mj, res.qpos, width=64, height=48, magnify=K, linear=lin, plot=False)
        try:
            none.frame(1.0)
            base = none.ngeom
        finally:
            none.close()
        for t in (0.5, 1.0, 2.0, 3.0):
            p.frame(t)
            i = mj.at(t)
            assert p.ngeom - base == n_seg               # one capsule per ghost segment, all in the scene
            hub_xy, th = lin.hub[i, :2], lin.hub[i, 2]
            for a, app in enumerate(apps):
                P = p.drawn["ghost"][app.name]
                # the drawn tip in the appendage's own axes: along e_a at r_a + L_a, K w_a(L_a) along n_a
                # (1e-9 m: the world coordinates of a few metres are rotated back, ~1e-15 m round-off)
                ang = th + math.radians(app.angle_deg)
                rel = P[-1] - hub_xy
                along = rel @ np.array([math.cos(ang), math.sin(ang)])
                w = rel @ _normal(ang) / K
                assert abs(along - (app.radius + app.length)) <= 1e-9
                assert abs(w - tips[app.name][i]) <= 1e-9, (t, app.name, w, tips[app.name][i])
                # the root is clamped at r_a e_a on the hub (the same 1e-9 m)
                assert np.linalg.norm(P[0] - hub_xy - app.radius * np.array([math.cos(ang), math.sin(ang)])) <= 1e-9
                # the reference line: from the MuJoCo hub centre along theta_0 + alpha_a, r_a + L_a long
                ref = p.drawn["reference"][app.name]
                u = np.array([math.cos(mj.theta0[i] + math.radians(app.angle_deg)),
                              math.sin(mj.theta0[i] + math.radians(app.angle_deg))])
                assert np.linalg.norm(ref[0] - p.data.xpos[p.hub_id][:2]) <= 1e-12
                assert np.linalg.norm(ref[1] - ref[0] - (app.radius + app.length) * u) <= 1e-9
            # the scene holds those capsules: the last one of each ghost ends at the drawn tip
            # (1e-5 m: mjvGeom stores float32, ~3e-7 relative on coordinates of ~3 m)
            ends = _capsule_ends(p.renderer.scene, base, n_seg)
            for app in apps:
                tip = p.drawn["ghost"][app.name][-1]
                assert np.min(np.linalg.norm(ends - tip, axis=1)) <= 1e-5, app.name
        # the recorded tips really differ between the appendages (a swapped index would show)
        assert np.max(np.abs(tips[apps[0].name] - tips[apps[1].name])) > 0.01
    finally:
        p.close()


def _capsule_ends(scene, first, n):
    """(2n, 2) x, y of both ends of the scene's capsules first .. first + n - 1 (mjv_connector:
    pos the midpoint, mat's third column the axis, size[2] the half length)."""
    out = []
    for k in range(first, first + n):
        g = scene.geoms[k]
        ax = np.asarray(g.mat, dtype=float).reshape(3, 3)[:, 2]
        c = np.asarray(g.pos, dtype=float)
        h = float(g.size[2])
        out += [(c - h * ax)[:2], (c + h * ax)[:2]]
    return np.array(out)


def test_ghost_tip_lies_at_the_mujoco_tip_of_its_appendage(skew):
    # a second method: the linear model's ghost tip at true scale where MuJoCo's tip site of
    # the same appendage is (|tip| < 3 % of L here); the two differ by the chain's
    # foreshortening (~tip^2 / L) and the plants' < 1 % difference in deflection, with a
    # bound of 0.1 |tip| + 1 mm for the hub's own position (the models agree on it to ~0.1 mm);
    # a wrong direction or appendage would be off by ~2 |tip| or metres
    s, res, ghosts = skew
    mj, lin = res.trajectories["mujoco"], res.trajectories["linear"]
    # magnified K times, both move K times as far (the chain's hinge angles times K): the bound
    # with K w in place of w
    for K in (1.0, 3.0):
        p = rd.Panel(res.chain, mj, res.qpos, width=64, height=48, ghost=ghosts, linear=lin, plot=False,
                     magnify=K)
        try:
            for t in (1.0, 1.6, 2.5):
                p.frame(t)
                i = mj.at(t)
                for app in s.vehicle.appendages:
                    site = p.data.site(f"{app.name}_tip").xpos[:2]
                    w = K * abs(mj.meta["tips_m"][app.name][i])
                    assert w > 0.005
                    gap = np.linalg.norm(p.drawn["ghost"][app.name][-1] - site)
                    assert gap <= w * w / app.length + 0.1 * w + 1e-3, (K, t, app.name, gap, w)
        finally:
            p.close()


# -- every appendage drawn: frames differ where each one is --------------------------------------

def _near(pix, poly, tol):
    """Whether every changed pixel (rows, cols) lies within tol px of the polyline poly (K, 2) (col, row)."""
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(poly[:-1], poly[1:])])
    pc = np.column_stack([pix[1] + 0.5, pix[0] + 0.5])
    d = np.min(np.linalg.norm(pc[:, None, :] - dense[None, :, :], axis=2), axis=1)
    return d.max() <= tol, d.max()


def _hide(model, app):
    """Put appendage ``app``'s geoms (links and tip body) in group 5, which MuJoCo does not draw."""
    for g in range(model.ngeom):
        body = model.body(int(model.geom_bodyid[g])).name
        if body == f"{app}_root" or body.startswith(f"{app}_link_"):
            model.geom_group[g] = 5


def test_frames_differ_where_each_appendage_is(skew):
    s, res, ghosts = skew
    mj, lin = res.trajectories["mujoco"], res.trajectories["linear"]
    W, H, K, t = 160, 120, 5.0, 2.0
    kw = dict(width=W, height=H, magnify=K, linear=lin, plot=False, reference=False)
    i = mj.at(t)

    def frame(ghost=None, hide=None):
        p = rd.Panel(res.chain, mj, res.qpos, ghost=ghost, **kw)
        try:
            if hide:
                _hide(p.model, hide)
            f = p.frame(t).astype(int)
            chains = {a.name: _chain_line(p, a) for a in s.vehicle.appendages}
            return f, chains, p.px_per_m, p
        finally:
            p.close()

    full, chains, ppm, p = frame()
    vr_px = 0.01 * max(a.length for a in s.vehicle.appendages) * ppm
    for a, app in enumerate(s.vehicle.appendages):
        # the chain: hiding appendage a's links and tip body changes pixels, all of them on its
        # projected chain (tip sphere radius 3 vr + 2.5 px of antialiasing and half-pixel grid)
        f, *_ = frame(hide=app.name)
        pix = np.nonzero(np.any(f != full, axis=2))
        length_px = app.length * ppm
        assert len(pix[0]) >= length_px, (app.name, len(pix[0]), length_px)
        ok, dmax = _near(pix, p.pixel(chains[app.name]), 3 * vr_px + 2.5)
        assert ok, (app.name, dmax)
        # the ghost: adding appendage a's ghost alone changes pixels on its projected band only
        g, *_ = frame(ghost=[ghosts[a]])
        pix = np.nonzero(np.any(g != full, axis=2))
        assert len(pix[0]) >= 0.5 * length_px, (app.name, len(pix[0]))
        ok, dmax = _near(pix, p.pixel(ghosts[a].points(i, K)), rd.GHOST_RADIUS * vr_px + 2.5)
        assert ok, (app.name, dmax)


def _chain_line(panel, app):
    """(links + 2, 2) world x, y of appendage ``app``'s chain in the posed render data: root, hinges, tip."""
    d, m = panel.data, panel.model
    names = [f"{app.name}_root"] + [f"{app.name}_link_{k}" for k in range(1, panel.chain.links + 1)]
    pts = [d.xpos[m.body(n).id][:2] for n in names] + [d.site(f"{app.name}_tip").xpos[:2]]
    return np.array(pts)


def test_every_appendage_has_visible_geoms_in_the_render_model(asym):
    # MuJoCo draws geom groups 0-2 by default with alpha > 0: every link of every appendage
    # (a capsule each) and every tip body with a mass (a sphere)
    s, res, _ = asym
    p = rd.Panel(res.chain, res.trajectories["mujoco"], res.qpos, width=32, height=24, plot=False)
    try:
        m = p.model
        for app in s.vehicle.appendages:
            bodies = {f"{app.name}_root"} | {f"{app.name}_link_{k}" for k in range(1, res.chain.links + 1)}
            geoms = [g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name in bodies]
            caps = [g for g in geoms if m.geom_type[g] == 3]               # mjGEOM_CAPSULE
            assert len(caps) == res.chain.links + 1
            assert app.tip_mass > 0 and m.geom(f"{app.name}_tipmass").id in geoms
            assert all(m.geom_group[g] <= 2 and m.geom_rgba[g][3] > 0 for g in geoms)
    finally:
        p.close()


# -- HUD and plot: every appendage's tip ------------------------------------------------------------

def test_hud_and_plot_carry_every_appendage_in_its_colour(asym):
    s, res, ghosts = asym
    mj, lin = res.trajectories["mujoco"], res.trajectories["linear"]
    W, H = 320, 240
    p = rd.Panel(res.chain, mj, res.qpos, width=W, height=H, ghost=ghosts, linear=lin, label="asym")
    try:
        f = p.frame(2.0).astype(int)
        bar = p.bar
        px, py = p.plot_xy
        pw, ph = p.plot.w, p.plot.h
        assert bar == 3 * (p.fs + 3) + 2                    # a third HUD row for the tips
        for a, app in enumerate(s.vehicle.appendages):
            rgb = np.array(rd.APP_RGB[a])
            # both plants' tips of every appendage feed the plot
            assert np.array_equal(p.tips_mj[app.name], np.asarray(mj.meta["tips_m"][app.name]))
            assert np.array_equal(p.tips_lin[app.name], np.asarray(lin.meta["tips_m"][app.name]))

            def count(region):
                # pixels of this hue: small antialiased text on black is the colour times its
                # coverage, so compare directions (cos >= 0.998, ~3.6 deg; any two of the palette's
                # colours are >= 9.8 deg apart) among pixels brighter than 60 (the plot's
                # background is (16, 16, 24))
                v = region.reshape(-1, 3).astype(float)
                bright = v.max(axis=1) > 60
                cos = v @ rgb / (np.linalg.norm(v, axis=1) * np.linalg.norm(rgb) + 1e-300)
                return int(np.sum(bright & (cos >= 0.998)))
            # the HUD's tip row and the plot's curves show this appendage's colour
            assert count(f[2 * (p.fs + 3):bar]) >= 10, app.name
            assert count(f[py + p.fs + 2:py + ph - p.fs - 2, px:px + pw]) >= 10, app.name
        # the linear model's dashed curve of every appendage is in the plot: without the linear
        # trajectory the plot loses pixels of each appendage's colour
        q = rd.Panel(res.chain, mj, res.qpos, width=W, height=H, label="asym")
        try:
            with_lin = np.asarray(p.plot.img, dtype=int)[..., :3]
            without = np.asarray(q.plot.img, dtype=int)[..., :3]
        finally:
            q.close()
        changed = np.any(with_lin != without, axis=2)
        for a, app in enumerate(s.vehicle.appendages):
            lighter = [round(0.5 * c + 127.5) for c in rd.APP_RGB[a]]      # the dashed curve's tint
            hit = np.all(with_lin == np.array(lighter), axis=2) & changed
            assert hit.sum() >= 10, app.name
    finally:
        p.close()


def test_plot_sits_in_a_corner_the_appendages_do_not_sweep():
    # two-arrays' 90 deg slew sweeps px through the first quadrant and mx through the third,
    # across the bottom-left corner the one-beam panel uses: the plot goes where no link of
    # either chain passes during the run (checked on the posed chain, not on the sweep the
    # placement samples)
    s, res, _ = _fly("two-arrays", ["maneuver.post_s=0"])
    mj = res.trajectories["mujoco"]
    p = rd.Panel(res.chain, mj, res.qpos, width=160, height=120)
    try:
        x0, y0 = p.plot_xy
        assert (x0, y0) != (3, p.height - p.plot.h - 3)            # not the one-beam corner here
        for t in np.linspace(0.0, p.t_end, 9):
            p.frame(t)
            for app in s.vehicle.appendages:
                line = p.pixel(_chain_line(p, app))
                dense = np.concatenate([np.linspace(a, b, 30) for a, b in zip(line[:-1], line[1:])])
                inside = ((dense[:, 0] >= x0) & (dense[:, 0] <= x0 + p.plot.w)
                          & (dense[:, 1] >= y0) & (dense[:, 1] <= y0 + p.plot.h))
                assert not inside.any(), (t, app.name)
    finally:
        p.close()


# -- the videos ------------------------------------------------------------------------------------

def _read(path):
    import imageio.v3 as iio
    return np.stack(list(iio.imiter(path)))


# the built-ins, and asymmetric with its second appendage the longer one (3.5 m against 2.5 m):
# its tip, relative to its own length, is then the largest, which --magnify auto must see
VIDEOS = [(n, []) for n in ("two-arrays", "tip-payload", "asymmetric", "two-arrays-closed",
                            "tip-payload-closed", "asymmetric-closed")] + [("asymmetric", ["appendages.mx.length=3.5"])]


@pytest.mark.parametrize("name,extra", VIDEOS, ids=[" ".join([n, *e]) for n, e in VIDEOS])
def test_vehicle_render_writes_a_readable_video(tmp_path, capsys, name, extra):
    out = tmp_path / "v.mp4"
    fps, W, H = 2, 64, 48
    sets = SHORT + extra
    rc = main(["render", name, *sum((["--set", kv] for kv in sets), []), "--fps", str(fps),
               "--width", str(W), "--height", str(H), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    f = _read(out)
    s = scenario.load(name, sets)
    tf = 2 * math.sqrt(math.radians(30) / s.maneuver.c)          # bang-bang: t_f = 2 sqrt(theta_f / c)
    assert f.shape == (math.floor(tf * fps) + 1, H, W, 3)
    assert np.abs(f[-1].astype(int) - f[0].astype(int)).mean() > 1.0     # the vehicle turned
    # --magnify auto looks at the largest tip over its own appendage's length, both plants
    from mjslew.run import run
    res = run(s, ("linear", "mujoco"))
    ratio = max(np.max(np.abs(tr.meta["tips_m"][a.name])) / a.length
                for tr in res.trajectories.values() for a in s.vehicle.appendages)
    line = next(ln for ln in text.splitlines() if ln.startswith("deflection x"))
    pct = float(line.split("largest |tip|/L ")[1].split(" %")[0])
    assert pct == pytest.approx(100 * ratio, rel=1e-3)          # printed to 4 significant digits
    assert float(line.split()[1][1:]) == rd.auto_magnify(ratio, 1.0)
    peak = max(np.max(np.abs(w)) for tr in res.trajectories.values() for w in tr.meta["tips_m"].values())
    ft = float(line.split("peak |tip| ")[1].split(" ft")[0])
    assert ft == pytest.approx(peak / 0.3048, rel=5e-3)         # printed to 3 significant digits
    if extra:                       # the case is what it claims: the second appendage's tip rules
        first = max(np.max(np.abs(tr.meta["tips_m"]["px"])) for tr in res.trajectories.values()) / 2.5
        assert ratio > 1.2 * first


def test_fe_with_a_vehicle_is_refused_before_any_simulation(tmp_path, capsys, monkeypatch):
    import mjslew.run

    def no_run(*a, **k):
        raise AssertionError("simulated before the input was checked")
    monkeypatch.setattr(mjslew.run, "run", no_run)
    out = tmp_path / "v.mp4"
    rc = main(["render", "two-arrays", "--fe", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "--fe" in err[0] and "[[appendages]]" in err[0], err
    assert list(tmp_path.iterdir()) == []
