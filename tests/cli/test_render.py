"""``mjslew render``: the linear state record, the ghost and reference geometry, auto magnification,
the video files (single and --compare) and bad --compare input.

Frames are rendered small (64x48 .. 160x120) and at a few fps to stay fast; MUJOCO_GL is chosen
by tests/conftest.py (osmesa without a display) before MuJoCo is imported.
"""
import math
import time

import numpy as np
import pytest

from mjslew import scenario
from mjslew.analysis import render as rd
from mjslew.cli import main
from mjslew.maneuvers import BangBang
from mjslew.model import quasimodal
from mjslew.plants import linear as lin
from mjslew.plants.common import time_grid
from mjslew.trajectory import Trajectory

# A 30 deg uncontrolled slew of the paper spacecraft (t_f = 2 sqrt(theta/c) = 2.05 s): large
# enough deflection to see, small enough early on (|tip| < 0.1 L before 0.5 s) for the
# linear model and MuJoCo to agree.
SLEW30 = ["maneuver.angle_deg=30", "maneuver.post_s=0"]


@pytest.fixture(scope="module")
def slew30():
    from mjslew.run import run
    s = scenario.load("paper", SLEW30)
    res = run(s, ("linear", "mujoco"), keep_qpos=True)
    qm = quasimodal.from_scenario(s)
    return s, res, qm, rd.ghost_from_linear(res.trajectories["linear"], qm.modes, s.hub.radius)


# -- auto magnification: the rule in closed form -----------------------------------------

def test_nice_125_switches_at_the_log_midpoints():
    # nearest on a log scale: 1|2 switch at sqrt(2), 2|5 at sqrt(10), 5|10 at sqrt(50)
    for lo, hi, edge in ((1, 2, math.sqrt(2)), (2, 5, math.sqrt(10)), (5, 10, math.sqrt(50))):
        for k in (-3, 0, 2):
            assert rd.nice_125(edge * 10**k * 0.999) == pytest.approx(lo * 10**k, rel=1e-12)
            assert rd.nice_125(edge * 10**k * 1.001) == pytest.approx(hi * 10**k, rel=1e-12)
    for v in (1.0, 2.0, 5.0, 20.0, 500.0):
        assert rd.nice_125(v) == pytest.approx(v, rel=1e-12)
    with pytest.raises(ValueError):
        rd.nice_125(0.0)


def test_auto_magnify_follows_the_rule():
    L = 7.3152
    # below 2 % of L: K = nice_125(0.1 L / peak); e.g. 0.1 % -> 100, 0.3 % -> 33.3 -> 50, 0.4 % -> 25 -> 20
    assert rd.auto_magnify(0.001 * L, L) == 100.0
    assert rd.auto_magnify(0.003 * L, L) == 50.0
    assert rd.auto_magnify(0.004 * L, L) == 20.0
    assert rd.auto_magnify(0.0199 * L, L) == 5.0
    # at or above the threshold, or nothing to show: true scale; the cap holds
    assert rd.auto_magnify(0.02 * L, L) == 1.0
    assert rd.auto_magnify(0.5 * L, L) == 1.0
    assert rd.auto_magnify(0.0, L) == 1.0
    assert rd.auto_magnify(1e-9 * L, L) == rd.MAGNIFY_MAX
    # the magnified peak appears within a factor sqrt(2.5) of 10 % of L (2 -> 5 is the widest step)
    for p in np.geomspace(1e-4, 0.0199, 97):
        K = rd.auto_magnify(p * L, L)
        assert 0.1 / math.sqrt(2.5) <= K * p <= 0.1 * math.sqrt(2.5), (p, K)


# -- the linear state record ---------------------------------------------------------------

@pytest.mark.parametrize("compiled", [True, False])
def test_linear_state_record_reproduces_the_tip(compiled):
    s = scenario.load("paper", SLEW30 + ["maneuver.post_s=0.3"])
    man = BangBang.from_scenario(s)
    plant = lin.LinearPlant(quasimodal.from_scenario(s), man)
    g = time_grid(man.tf + 0.3, 2e-3, 0.01)
    tr = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, compiled=compiled,
                      keep_state=True)
    assert tr.state.shape == (len(tr.t), plant.n)
    # tip = tip_row @ x and the rigid perturbations = C_y x, sample by sample; 1e-12 of the
    # scale: the same products, summed in another order at most
    tip = tr.state @ plant.tip_row
    assert np.max(np.abs(tip - tr.tip)) <= 1e-12 * np.max(np.abs(tr.tip))
    assert np.allclose(tr.state @ plant.Cy[:3].T, tr.v_hub, rtol=0, atol=1e-12 * np.max(np.abs(tr.v_hub)))
    assert np.max(np.abs(tr.tip)) > 0.1                       # a real deflection was recorded
    plain = lin.simulate(plant, g, scenario=s.name, I_C=s.inertia_cm, d=s.cm_offset, compiled=compiled)
    assert plain.state is None and plain.equals(Trajectory(**{**tr.__dict__, "state": None}))


def test_state_survives_save_and_load(tmp_path, slew30):
    _, res, qm, _ = slew30
    tr = res.trajectories["linear"]
    assert tr.state is not None and tr.state.shape[1] == 6 + 2 * qm.N   # run(keep_qpos=True) asks for it
    tr.save(tmp_path / "t.npz")
    back = Trajectory.load(tmp_path / "t.npz")
    assert np.array_equal(back.state, tr.state) and back.equals(tr)


# -- the ghost: the linear model's beam ------------------------------------------------------

def test_ghost_shape_root_tip_and_world_position(slew30):
    s, res, qm, g = slew30
    tr, mj = res.trajectories["linear"], res.trajectories["mujoco"]
    L = s.beam.length
    # clamped root: w(0) = 0 in every mode (1e-12 L: round-off of the FE shape rows)
    assert np.max(np.abs(g.w[:, 0])) <= 1e-12 * L
    # tip station = the linear plant's own tip (a different product: modes.w(L) vs qm.tip_w)
    assert np.max(np.abs(g.w[:, -1] - tr.tip)) <= 1e-12 * np.max(np.abs(tr.tip))
    # the ghost's tip where MuJoCo's tip site is, early in the slew (|tip| < 0.1 L): the two
    # differ by the chain's foreshortening (~tip^2 / L, absent from the linear model) and the
    # models' ~5 % difference in deflection; a sign or frame error would be ~2 |tip| off
    p = rd.Panel(res.chain, mj, res.qpos, width=64, height=48, ghost=g, linear=tr, plot=False)
    try:
        for t in (0.2, 0.3, 0.45):
            p.frame(t)
            i = mj.at(t)
            tip_mj = p.data.site("tip").xpos[:2]
            w = abs(mj.tip[i])
            assert 0.05 < w < 0.1 * L
            assert np.linalg.norm(g.points(i)[-1] - tip_mj) <= w * w / L + 0.05 * w, t
            # magnified: the ghost tip moves K times as far from the undeformed line
            th = g.hub[i, 2]
            n = np.array([-math.sin(th), math.cos(th)])
            assert (g.points(i, 7.0)[-1] - g.hub[i, :2]) @ n == pytest.approx(7.0 * tr.tip[i], rel=1e-12)
    finally:
        p.close()


def _projector(panel):
    """World (x, y) at z ~ 0 -> pixel (column, row) centres of the panel's top camera."""
    cam = panel.model.cam("top")
    z = float(cam.pos[2])
    scale = (panel.height / 2) / (z * math.tan(math.radians(float(cam.fovy[0]) / 2)))
    return lambda xy: np.column_stack([panel.width / 2 + xy[:, 0] * scale,
                                       panel.height / 2 - xy[:, 1] * scale]), scale


def _near(pix, poly, tol):
    """Whether every pixel (row, col) lies within tol px of the polyline poly (K, 2) (col, row)."""
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in zip(poly[:-1], poly[1:])])
    pc = np.column_stack([pix[1] + 0.5, pix[0] + 0.5])
    d = np.min(np.linalg.norm(pc[:, None, :] - dense[None, :, :], axis=2), axis=1)
    return d.max() <= tol, d.max()


def test_ghost_and_reference_are_drawn_where_they_belong(slew30):
    s, res, qm, g = slew30
    mj, tr = res.trajectories["mujoco"], res.trajectories["linear"]
    W, H = 160, 120
    kw = dict(width=W, height=H, linear=tr, plot=False)
    t = 0.6
    i = mj.at(t)
    K = 3.0
    frames, ngeom = {}, {}
    for key, ghost, ref in (("none", None, False), ("ghost", g, False), ("ref", None, True)):
        p = rd.Panel(res.chain, mj, res.qpos, ghost=ghost, reference=ref, magnify=K, **kw)
        try:
            frames[key] = p.frame(t).astype(int)
            ngeom[key] = p.ngeom
            proj, scale = _projector(p)
        finally:
            p.close()
    hub_px = proj(mj.hub[i:i + 1, :2])[0]                   # the recorded hub centre
    # one capsule per ghost segment, one line for theta_0
    assert ngeom["ghost"] - ngeom["none"] == len(g.s) - 1
    assert ngeom["ref"] - ngeom["none"] == 1
    vr_px = 0.01 * s.beam.length * scale
    # the ghost changes pixels, all of them on the projected ghost beam (its radius + 2.5 px of
    # antialiasing and the panel's half-pixel grid)
    pix = np.nonzero(np.any(frames["ghost"] != frames["none"], axis=2))
    assert len(pix[0]) >= 10
    ok, dmax = _near(pix, proj(g.points(i, K)), rd.GHOST_RADIUS * vr_px + 2.5)
    assert ok, dmax
    # the reference line: from the hub centre along theta_0, r + L long (2 px line + 1.5 px)
    pix = np.nonzero(np.any(frames["ref"] != frames["none"], axis=2))
    assert len(pix[0]) >= 10
    th, ell = float(mj.theta0[i]), s.hub.radius + s.beam.length
    seg = np.array([hub_px, hub_px + ell * scale * np.array([math.cos(th), -math.sin(th)])])
    ok, dmax = _near(pix, seg, 2.5)
    assert ok, dmax


# -- the videos --------------------------------------------------------------------------------

def _read(path):
    import imageio.v3 as iio
    return np.stack(list(iio.imiter(path)))


def test_render_auto_magnified_video(tmp_path, capsys):
    # a 1 deg slew at c = 0.01 rad/s^2 (t_f = 2 sqrt(theta/c) = 2.642 s) barely bends the beam
    out = tmp_path / "v.mp4"
    rc = main(["render", "paper", "--set", "maneuver.angle_deg=1", "--set", "maneuver.c=0.01",
               "--set", "maneuver.post_s=0", "--fps", "5", "--width", "64", "--height", "48", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    f = _read(out)
    tf = 2 * math.sqrt(math.radians(1) / 0.01)
    assert f.shape == (math.floor(tf * 5) + 1, 48, 64, 3)          # t = 0 and the last sample both drawn
    line = next(ln for ln in text.splitlines() if ln.startswith("deflection x"))
    K = float(line.split()[1][1:])
    pct = float(line.split(" ft = ")[1].split(" %")[0])
    assert pct < 100 * rd.AUTO_THRESHOLD and K == rd.auto_magnify(pct / 100, 1.0) and K > 1
    assert "auto" in line


def test_compare_video_two_labelled_panels(tmp_path, capsys):
    # A: 30 deg (t_f = 2.047 s), B: 60 deg (t_f = 2.894 s); --set post_s=0 applies to both;
    # paper-fig2 is the paper spacecraft too, named so that the labels differ in a 64 px panel
    out = tmp_path / "c.mp4"
    fps, W, H = 4, 64, 48
    rc = main(["render", "--compare", "paper maneuver.angle_deg=30", "paper-fig2 maneuver.angle_deg=60",
               "--set", "maneuver.post_s=0", "--magnify", "2", "--fps", str(fps), "--width", str(W),
               "--height", str(H), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "deflection x2 (as given" in text
    f = _read(out).astype(int)
    tfB = 2 * math.sqrt(math.radians(60) / 0.5)
    assert f.shape == (math.floor(tfB * fps) + 1, H, 2 * W, 3)     # as long as the longer run
    left, right = f[:, :, :W], f[:, :, W:]
    # each panel carries its own label: HUD text (bright pixels) in both bars, and they differ
    bar = 2 * (max(8, round(H / 38)) + 3)
    assert (left[0, :bar] > 128).any() and (right[0, :bar] > 128).any()
    assert np.abs(left[0, :bar] - right[0, :bar]).mean() > 1.0
    # A holds its last frame once its run is over (t > 2.047 s: frames 9..11) while B still moves
    tfA = 2 * math.sqrt(math.radians(30) / 0.5)
    k0 = math.floor(tfA * fps) + 1
    held = max(np.abs(left[k] - left[k0]).mean() for k in range(k0, len(f)))
    moving = np.abs(right[-1] - right[k0]).mean()
    assert held < 0.5 and moving > 3 * held + 1.0, (held, moving)     # 0.5: H.264 re-encoding noise


# -- bad input: one line, before any simulation -------------------------------------------------

BAD_COMPARE = [
    (["--compare", "paper-fig2", ""], ["--compare", "empty"]),
    (["--compare", "paper-fig2", "paper-fig2 zvd"], ["'zvd' is not KEY=VALUE"]),
    (["--compare", "paper-fig2", "maneuver.kind=zvd"], ["not a scenario name or TOML path"]),
    (["--compare", "paper-fig2", "paper-fig2 'maneuver.kind=zvd"], ["--compare", "quotation"]),
    (["--compare", "paper-fig2", "nosuch"], ["--compare 'nosuch'", "not a built-in"]),
    (["--compare", "paper-fig2", "paper-fig2 maneuver.kind=zzz"], ["maneuver.kind", "zv, zvd"]),
    (["--compare", "paper-fig2", "paper-fig2 controller.kind=nosuch"], ["controller.kind", "nosuch"]),
    (["--compare", "paper-fig2 beam.EI=-1", "paper-fig2"], ["--compare 'paper-fig2 beam.EI=-1'", "beam.EI"]),
    (["paper-fig2", "--compare", "paper-fig2", "paper-fig2"], ["not both"]),
    ([], ["SCENARIO or --compare"]),
    (["paper-fig2", "--magnify", "big"], ["--magnify big", "auto"]),
]


@pytest.mark.parametrize("argv,needles", BAD_COMPARE, ids=[" ".join(a) for a, _ in BAD_COMPARE])
def test_bad_render_input_is_one_line_before_any_simulation(tmp_path, capsys, monkeypatch, argv, needles):
    import mjslew.run

    def no_run(*a, **k):
        raise AssertionError("simulated before the input was checked")
    monkeypatch.setattr(mjslew.run, "run", no_run)
    out = tmp_path / "v.mp4"
    t0 = time.perf_counter()
    rc = main(["render", *argv, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("mjslew: error: "), err
    for n in needles:
        assert n in err[0], (n, err[0])
    assert time.perf_counter() - t0 < 30 and list(tmp_path.iterdir()) == []


def test_output_file_replaces_an_existing_file(tmp_path):
    # a second render to the same path replaces the first video (a file there is not "a file
    # where a directory was expected"); a file as a parent is still refused
    from mjslew.errors import OutputError
    from mjslew.io import output_file
    f = tmp_path / "v.mp4"
    f.write_bytes(b"old")
    with output_file(f) as tmp:
        tmp.write_bytes(b"new")
    assert f.read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    with pytest.raises(OutputError, match="is a file, not a directory"):
        with output_file(f / "w.mp4"):
            pass


def test_render_fe_draws_a_third_beam(tmp_path):
    """--fe flies the Exudyn beam too and draws it as a green band: the frames with it differ
    from the frames without it (and only where the band is: the FE beam lies along the chain,
    so the changed pixels are a small fraction of the frame), and the video is whole."""
    pytest.importorskip("exudyn")
    common = ["render", "paper-fig2", "--set", "maneuver.angle_deg=30", "--set", "maneuver.post_s=0",
              "--fps", "2", "--width", "96", "--height", "72", "--no-ghost"]
    a, b = tmp_path / "a.mp4", tmp_path / "b.mp4"
    assert main(common + ["--out", str(a), "--quiet"]) == 0
    assert main(common + ["--fe", "--out", str(b), "--quiet"]) == 0
    fa, fb = _read(a), _read(b)
    assert fa.shape == fb.shape
    diff = np.abs(fa.astype(int) - fb.astype(int)).max(axis=-1) > 40
    assert diff.any()                                      # the band is drawn
    assert diff.mean() < 0.2                               # ... and nothing else moved much
