"""Nothing of the user's is lost or overwritten by a failure (issue 18).

* A folder is replaced only when mjslew's own manifest lists every file in it with the size
  and SHA-256 it had when mjslew wrote it (checked here with :mod:`hashlib`, independently).
* Write failures are real: a full disk is a small tmpfs (root only; skipped elsewhere), a
  file-size limit is ``RLIMIT_FSIZE`` in a child process, a read-only file system is a tmpfs
  mounted read-only, and a directory where a file goes is a directory.  Each is one line,
  exit code 4 (WriteError), the previous output untouched and no temporary left.
  EACCES is not tested: these tests run as root, for whom file permissions do not apply.
* Killed writers (SIGKILL) leave ``.mjslew-tmp-PID-*`` temporaries that the next write
  removes - only those of dead processes.
"""
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

from mjslew.cli import main
from mjslew.errors import EXIT, WriteError

CLI = [sys.executable, "-m", "mjslew.cli"]
RUN = ["run", "paper-fig2", "--plant", "linear", "--quiet"]      # ~0.7 s, a 333 kB folder


def _cli(argv, preexec_fn=None, env=None, timeout=300):
    return subprocess.run(CLI + argv, capture_output=True, text=True, timeout=timeout,
                          preexec_fn=preexec_fn, env=env)


def _one_line(r_or_err, rc):
    err = r_or_err.stderr.strip().splitlines()
    assert r_or_err.returncode == rc, (r_or_err.returncode, err)
    assert len(err) == 1 and err[0].startswith("mjslew: error: ") and "Traceback" not in r_or_err.stderr, err
    return err[0]


def _snapshot(d):
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


# ------------------------------------------------------------------------------------------
# a folder is an earlier run only if its verified manifest says so
# ------------------------------------------------------------------------------------------

def test_look_alike_files_without_manifest_are_never_replaced(tmp_path, capsys):
    # the user's own files named like run outputs (what the pre-manifest rule replaced)
    d = tmp_path / "paper"
    d.mkdir()
    (d / "fig1_my_paper.png").write_bytes(b"\x89PNG my figure")
    (d / "claims.md").write_text("my claims")
    before = _snapshot(d)
    rc = main(RUN + ["--out", str(d)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT["input"] and len(err) == 1, err
    assert str(d) in err[0] and ("'claims.md'" in err[0] or "'fig1_my_paper.png'" in err[0])
    assert "no mjslew manifest" in err[0]
    assert _snapshot(d) == before and sorted(p.name for p in tmp_path.iterdir()) == ["paper"]


def test_manifest_records_each_files_size_and_sha256(tmp_path):
    d = tmp_path / "D"
    assert main(RUN + ["--out", str(d)]) == 0
    man = json.loads((d / "manifest.json").read_text())
    files = sorted(p.name for p in d.iterdir() if p.name != "manifest.json")
    assert sorted(man["files"]) == files == sorted(man["verify"])
    for f in files:
        data = (d / f).read_bytes()
        assert man["verify"][f] == {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


@pytest.mark.parametrize("change,needle", [
    ("edit", "SHA-256 differs"),          # same size, other content: only the hash can tell
    ("grow", "size differs"),
    ("add", "not listed"),
    ("old_manifest", "manifest.json"),    # a manifest without sizes and hashes cannot verify
    ("symlink", "not a regular file"),
])
def test_a_run_folder_changed_by_the_user_is_refused(tmp_path, capsys, change, needle):
    d = tmp_path / "D"
    assert main(RUN + ["--out", str(d)]) == 0
    s = (d / "summary.json").read_text()
    if change == "edit":
        (d / "summary.json").write_text(s.replace("{", "[", 1))
    elif change == "grow":
        (d / "summary.json").write_text(s + "my note\n")
    elif change == "add":
        (d / "notes.txt").write_text("mine")
    elif change == "old_manifest":
        man = json.loads((d / "manifest.json").read_text())
        (d / "manifest.json").write_text(json.dumps({"command": man["command"], "files": man["files"]}))
    elif change == "symlink":
        (tmp_path / "thesis.tex").write_text("precious")
        (d / "link.tex").symlink_to(tmp_path / "thesis.tex")
    before = _snapshot(d)
    rc = main(RUN + ["--out", str(d)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT["input"] and len(err) == 1 and needle in err[0] and str(d) in err[0], err
    assert _snapshot(d) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["D"] + (["thesis.tex"] if change == "symlink" else []))
    if change == "symlink":
        assert (tmp_path / "thesis.tex").read_text() == "precious"


def test_a_verified_run_is_replaced_whole(tmp_path):
    d = tmp_path / "D"
    assert main(RUN + ["--out", str(d)]) == 0
    assert main(["run", "paper-fig2", "--plant", "linear", "--set", "maneuver.post_s=0.5", "--quiet",
                 "--out", str(d)]) == 0
    assert json.loads((d / "summary.json").read_text()) != {}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]      # no temporaries, no lock


# ------------------------------------------------------------------------------------------
# killed writers: their temporaries are removed by the next write, only theirs
# ------------------------------------------------------------------------------------------

def test_a_killed_run_leaves_a_temporary_the_next_run_removes(tmp_path):
    d = tmp_path / "D"
    r = _cli(RUN + ["--out", str(d)], env={**os.environ, "MJSLEW_FAULT": "kill@write"})
    assert r.returncode == -signal.SIGKILL
    left = [p.name for p in tmp_path.iterdir()]
    assert not d.exists() and any(n.startswith(".mjslew-tmp-") for n in left), left
    # a live process's temporary beside it (this test's pid) and a user's file are left alone
    live = tmp_path / f".mjslew-tmp-{os.getpid()}-D.keepme"
    live.mkdir()
    (tmp_path / ".mjslew-tmp-notes").write_text("mine")
    r = _cli(RUN + ["--out", str(d)])
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([".mjslew-tmp-notes", live.name, "D"])


def test_stale_report_temporaries_are_removed_by_the_next_write(tmp_path):
    # a folder without a lock (a sweep folder: report.md, results.parquet, trajectories):
    # the next write removes temporaries of dead processes older than itself, nothing else
    killed = ("import sys, time; from mjslew.io import atomic_path\n"
              "with atomic_path(sys.argv[1]) as tmp:\n"
              "    tmp.write_text('half a report'); print(tmp, flush=True); time.sleep(60)\n")
    child = subprocess.Popen([sys.executable, "-c", killed, str(tmp_path / "report.md")], stdout=subprocess.PIPE,
                             text=True)
    stale = tmp_path / os.path.basename(child.stdout.readline().strip())
    child.send_signal(signal.SIGKILL)                    # mid-write: its temporary stays behind
    child.wait()
    dead = str(child.pid)
    assert stale.name.startswith(f".mjslew-tmp-{dead}-report.md.") and stale.exists()
    live = tmp_path / f".mjslew-tmp-{os.getpid()}-report.md.abcdefgh.md"
    live.write_text("being written")
    mine = tmp_path / ".mjslew-tmp-x-report.md"
    mine.write_text("a user's file in the pattern's shape but without a pid")
    time.sleep(0.02)
    code = ("import sys; from mjslew.io import write_text; write_text(sys.argv[1], 'ok')")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "report.md")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([live.name, mine.name, "report.md"])
    # a temporary newer than the writing process is not removed (it may be a writer just started)
    young = tmp_path / f".mjslew-tmp-{dead}-x.md.abcdefgh.md"
    young.write_text("?")
    from mjslew.io import remove_stale_temporaries
    assert young.name not in remove_stale_temporaries(tmp_path / "sub_never_seen")   # other folder: nothing
    import mjslew.io as mio
    mio._swept.discard(os.path.abspath(tmp_path))
    assert remove_stale_temporaries(tmp_path) == []              # newer than this process
    assert young.exists()


# ------------------------------------------------------------------------------------------
# write failures: one line, exit 4, the previous output untouched, no temporary left
# ------------------------------------------------------------------------------------------

def _mount_tmpfs(where, size, ro=False):
    where.mkdir()
    opts = f"size={size}" + (",ro" if ro else "")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}): needs root")


@pytest.fixture
def small_disk(tmp_path):
    mounts = []

    def make(name, size, ro=False):
        p = tmp_path / name
        _mount_tmpfs(p, size, ro)
        mounts.append(p)
        return p
    yield make
    for p in mounts:
        subprocess.run(["umount", "-l", str(p)], capture_output=True)


def test_full_disk_keeps_the_previous_run(small_disk):
    # 512 kB: one linear run (333 kB) fits; while it is there, a second does not
    disk = small_disk("disk", "512k")
    d = disk / "D"
    r = _cli(RUN + ["--out", str(d)])
    assert r.returncode == 0, r.stderr
    before = _snapshot(d)
    r = _cli(RUN + ["--set", "maneuver.post_s=0.5", "--out", str(d)])
    line = _one_line(r, EXIT["write"])
    assert "No space left on device" in line and str(d) in line, line
    assert _snapshot(d) == before
    assert sorted(p.name for p in disk.iterdir()) == ["D"]          # no temporary, no lock


def test_file_size_limit_is_a_write_error_not_a_kill(tmp_path):
    # RLIMIT_FSIZE = 64 kB: the trajectory (250 kB) cannot be written. Python ignores
    # SIGXFSZ, so the write fails with EFBIG instead of the process dying.
    d = tmp_path / "D"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))
    r = _cli(RUN + ["--out", str(d)], preexec_fn=limit)
    line = _one_line(r, EXIT["write"])
    assert "File too large" in line and str(d) in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_read_only_file_system_is_refused_before_work(small_disk):
    disk = small_disk("ro", "64k", ro=True)
    r = _cli(RUN + ["--out", str(disk / "D")])
    line = _one_line(r, EXIT["input"])              # checked before anything is computed
    assert "Read-only file system" in line and str(disk / "D") in line
    with pytest.raises(WriteError, match="Read-only file system") as e:
        from mjslew.io import write_json
        write_json(disk / "summary.json", {"a": 1})
    assert e.value.path == str(disk / "summary.json")


def test_a_directory_where_a_file_goes(tmp_path):
    from mjslew.io import write_json, write_text
    (tmp_path / "report.md").mkdir()
    (tmp_path / "report.md" / "keep").write_text("mine")
    with pytest.raises(WriteError, match="report.md") as e:
        write_text(tmp_path / "report.md", "x")
    assert "directory" in e.value.reason.lower()
    assert (tmp_path / "report.md" / "keep").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]
    with pytest.raises(WriteError):
        write_json(tmp_path / "report.md" / "keep" / "x.json", {})    # a file where a folder goes


# ------------------------------------------------------------------------------------------
# video: a temporary, checked (ffmpeg's status, read back, frame count), then renamed
# ------------------------------------------------------------------------------------------

# a 30 deg slew of the paper spacecraft, t_f = 2 sqrt(theta/c) = 2.047 s, MuJoCo only (~1 s)
RENDER = ["render", "paper", "--set", "maneuver.angle_deg=30", "--set", "maneuver.post_s=0", "--no-ghost",
          "--fps", "5", "--quiet"]
SMALL_V = ["--width", "64", "--height", "48"]
BIG_V = ["--width", "320", "--height", "240"]


def _frames(path):
    import imageio_ffmpeg
    return imageio_ffmpeg.count_frames_and_secs(str(path))[0]


@pytest.fixture(scope="module")
def good_video(tmp_path_factory):
    """A small good video (11 frames: floor(2.047 s x 5 fps) + 1), made once."""
    p = tmp_path_factory.mktemp("good") / "v.mp4"
    r = _cli(RENDER + SMALL_V + ["--out", str(p)])
    assert r.returncode == 0, r.stderr
    assert _frames(p) == 11
    return p.read_bytes()


def test_render_over_a_file_size_limit_keeps_the_previous_video(tmp_path, good_video):
    v = tmp_path / "v.mp4"
    v.write_bytes(good_video)

    def limit():                          # 4 kB: the 320x240 video (~25 kB) cannot be written
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))
    r = _cli(RENDER + BIG_V + ["--out", str(v)], preexec_fn=limit)
    line = _one_line(r, EXIT["write"])
    assert str(v) in line and "file size limit" in line, line
    assert v.read_bytes() == good_video
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


def test_render_on_a_full_disk_keeps_the_previous_video(small_disk, good_video):
    disk = small_disk("vdisk", "128k")
    v = disk / "v.mp4"
    v.write_bytes(good_video)
    fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
    try:                                  # leave ~8 kB free: the lock fits, the video does not
        os.write(fd, b"\0" * (128 * 1024 - len(good_video) - 12 * 1024))
    finally:
        os.close(fd)
    r = _cli(RENDER + BIG_V + ["--out", str(v)])
    line = _one_line(r, EXIT["write"])
    assert str(v) in line and "No space left on device" in line, line
    assert v.read_bytes() == good_video
    assert sorted(p.name for p in disk.iterdir()) == ["filler", "v.mp4"]


def test_a_video_is_accepted_only_whole(tmp_path, good_video):
    from mjslew.analysis.render import check_video
    v = tmp_path / "v.mp4"
    v.write_bytes(good_video)
    check_video(v, 11)                                   # the real thing passes
    with pytest.raises(WriteError, match="holds 11 frames, 12 were rendered"):
        check_video(v, 12)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(good_video[: len(good_video) // 2])  # what a full disk leaves without the check
    with pytest.raises(WriteError, match="cannot be read back"):
        check_video(cut, 11, name=v)


def _living_in_group(pgid, wait_s=5.0):
    """Processes of group ``pgid`` that are not zombies (a zombie waits for init to reap it)."""
    deadline = time.time() + wait_s
    while True:
        pids = subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True).stdout.split()
        alive = []
        for pid in pids:
            try:
                with open(f"/proc/{pid}/stat") as f:
                    if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                        alive.append(pid)
            except OSError:
                pass
        if not alive or time.time() > deadline:
            return alive
        time.sleep(0.05)


@pytest.mark.parametrize("whom", ["group", "alone"])
def test_a_killed_render_leaves_the_previous_video_and_a_temporary_the_next_render_removes(tmp_path, good_video,
                                                                                          whom):
    v = tmp_path / "v.mp4"
    v.write_bytes(good_video)
    p = subprocess.Popen(CLI + RENDER + BIG_V + ["--fps", "30", "--out", str(v)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and not any(n.name.startswith(".mjslew-tmp-") and n.suffix == ".mp4"
                                             for n in tmp_path.iterdir()):
        time.sleep(0.02)
    while time.time() < deadline and not subprocess.run(["pgrep", "-g", str(p.pid), "ffmpeg"],
                                                        capture_output=True).stdout:
        time.sleep(0.02)                                 # until ffmpeg encodes
    assert p.poll() is None, "the render ended before ffmpeg was seen"
    if whom == "group":
        os.killpg(p.pid, signal.SIGKILL)                 # the CLI and its ffmpeg (same group)
    else:
        os.kill(p.pid, signal.SIGKILL)                   # the CLI alone: ffmpeg reads the end of its input
    p.wait()
    assert _living_in_group(p.pid) == []                # nothing of the render lives on
    assert v.read_bytes() == good_video
    assert any(n.name.startswith(".mjslew-tmp-") for n in tmp_path.iterdir())
    r = _cli(RENDER + SMALL_V + ["--out", str(v)])
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"] and _frames(v) == 11


def test_an_absurd_render_is_refused_before_anything_is_simulated(tmp_path, capsys, monkeypatch):
    import math
    import mjslew.run
    from mjslew.analysis import render as rd

    def no_run(*a, **k):
        raise AssertionError("simulated before the render was estimated")
    monkeypatch.setattr(mjslew.run, "run", no_run)
    v = tmp_path / "v.mp4"
    # post_s = 2900 s at 240 fps: ~700 000 frames of 4096x4096
    rc = main(["render", "paper", "--set", "maneuver.post_s=2900", "--fps", "240", "--width", "4096",
               "--height", "4096", "--out", str(v)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT["input"] and len(err) == 1, err
    tf = 2 * math.sqrt(math.radians(180) / 0.5)          # the paper's 180 deg slew at c = 0.5 rad/s^2
    frames = math.floor((tf + 2900) * 240) + 1
    assert f"{frames} frames of 4096x4096" in err[0] and "--force" in err[0], err
    assert "TB of raw RGB" in err[0] and "days to render" in err[0]
    assert list(tmp_path.iterdir()) == []
    # the estimate's parts, against their definitions
    e = rd.estimate_render(tf + 2900, 240, 4096, 4096)
    assert e.frames == frames and e.raw_bytes == 3 * 4096 * 4096 * frames
    assert e.seconds == pytest.approx(frames * (rd.RENDER_FRAME_S + 4096 ** 2 * (rd.RENDER_PIXEL_S
                                                                                 + rd.ENCODE_PIXEL_S)))
    # the defaults of a paper render are far inside the limits
    ok = rd.estimate_render(tf + 3.0, 30, 640, 480, panels=2)
    assert ok.frames < rd.MAX_RENDER_FRAMES / 100 and ok.seconds < rd.MAX_RENDER_S / 50


def test_a_protected_file_is_a_write_error_even_for_root(tmp_path):
    # chattr +i: the kernel refuses to replace the file whoever asks (EPERM), the permission
    # error a root test can cause (chmod does not stop root)
    from mjslew.io import write_json
    f = tmp_path / "summary.json"
    f.write_text('{"mine": 1}\n')
    r = subprocess.run(["chattr", "+i", str(f)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"chattr +i not possible here ({r.stderr.strip()})")
    try:
        with pytest.raises(WriteError, match="summary.json: Operation not permitted") as e:
            write_json(f, {"new": 2})
        assert e.value.path == str(f)
        assert f.read_text() == '{"mine": 1}\n'
        assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    finally:
        subprocess.run(["chattr", "-i", str(f)], capture_output=True)
