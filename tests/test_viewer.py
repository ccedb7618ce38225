"""The 3-D replay (conmech.viewer): the file, its frames, and what a real browser draws."""

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

import conmech as cm
from conmech.examples import ellipse as ex
from conmech.examples.registry import run_example

pytest.importorskip("meshcat")
from conmech import viewer  # noqa: E402


def test_frame_indices_keep_at_least_the_rate_and_the_last_sample():
    t = np.arange(0, 10.0005, 1e-3)
    idx = viewer.frame_indices(t, 30.0)
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert np.max(np.diff(t[idx])) <= 1 / 30.0 + 1e-9  # >= 30 frames per simulated second
    assert idx.size <= 10 * 34 + 2  # and not many more
    assert np.array_equal(viewer.frame_indices(t[:1]), [0])


def _ellipse_run(duration=2.0):
    sc = ex.hybrid_scenario()
    return cm.simulate(sc.plant, sc.controller, sc.q0, sc.v0, duration, description="ellipse")


def test_replay_file_is_self_contained_and_stores_each_shape_once(tmp_path):
    res = _ellipse_run()
    from conmech.examples.scenes import ellipse_scene

    info = viewer.write_replay(ellipse_scene(res, ex.X0, ex.Y0, "ellipse"), tmp_path / "replay.html")
    html = info.path.read_text()
    assert info.frames == viewer.frame_indices(res.t).size and abs(info.duration - 2.0) < 1e-9
    assert "MeshCat.Viewer" in html and "<script src" not in html
    assert not re.search(r"(src|href)\s*=\s*[\"']https?://", html)  # nothing fetched from a network
    assert "constraint force A^T lambda on the end point" in html and "N per" in html  # legend with the scale
    # 4 point/link bodies + the rail: geometry once, then per-frame poses only
    assert info.bytes < 1.2 * 1024**2


def test_replay_of_any_result_and_a_clear_error_when_there_is_no_picture(tmp_path):
    res = _ellipse_run(0.5)
    info = viewer.replay(res, ex.hybrid_scenario().plant, tmp_path / "r.html",
                         points=lambda q: np.array([[q[0] + ex.X0, q[1] + ex.Y0, 0.0]]))
    assert info.path.exists() and info.frames >= 15
    with pytest.raises(TypeError, match="points=lambda q"):
        viewer.replay(res, ex.hybrid_scenario().plant, tmp_path / "x.html")


def test_cli_viewer_flag_writes_replay_html(tmp_path):
    from conmech.cli import main

    assert main(["run", "ellipse", "--out", str(tmp_path / "e"), "--duration", "1", "--no-plot", "--viewer"]) == 0
    assert (tmp_path / "e" / "replay.html").stat().st_size > 500_000  # the viewer itself is ~0.85 MB


@pytest.mark.slow
def test_ur5_replay_of_ten_seconds_is_at_most_five_megabytes(tmp_path):
    pytest.importorskip("pinocchio")
    out = run_example("ur5-sphere", out=tmp_path / "u", duration=10.0, plot=False, viewer=True)
    rep = out.metrics["replay"]
    assert rep["size_bytes"] <= 5 * 1024**2 and rep["frames_per_second"] >= 30.0


# -- a real browser ------------------------------------------------------------------------------
def _browser():
    for name in ("chromium", "chromium-headless-shell", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    if os.environ.get("CONMECH_REQUIRE_BROWSER"):
        pytest.fail("CONMECH_REQUIRE_BROWSER is set but no Chromium was found")
    pytest.skip("no Chromium here (.ci/run installs it)")


def _shot(browser, html, t, png):
    """A headless screenshot of the replay paused at time t, with every network request refused."""
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND",
           "--virtual-time-budget=4000", "--window-size=800,600", f"--screenshot={png}", f"file://{html}#t={t}"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)
    import matplotlib.image

    return (matplotlib.image.imread(str(png))[..., :3] * 255).astype(int)


def _drawn(img):
    """Pixels that differ from the background (a vertical gradient: each row's colour at its
    left and right edges), in the central part (the legend and the controls bar left out)."""
    H, W, _ = img.shape
    bg = (img[:, :4].mean(axis=1) + img[:, -4:].mean(axis=1)) / 2
    diff = np.abs(img - bg[:, None, :]).max(axis=2) > 40
    core = np.zeros_like(diff)
    core[int(0.06 * H):int(0.75 * H), int(0.1 * W):int(0.9 * W)] = True
    return diff & core


def test_browser_draws_the_scene_and_plays_it(tmp_path):
    browser = _browser()
    from conmech.examples.scenes import ellipse_scene

    res = _ellipse_run(2.0)
    html = viewer.write_replay(ellipse_scene(res, ex.X0, ex.Y0, "ellipse"), tmp_path / "replay.html").path
    a = _shot(browser, html.resolve(), 0.1, tmp_path / "a.png")
    b = _shot(browser, html.resolve(), 1.9, tmp_path / "b.png")
    da, db = _drawn(a), _drawn(b)
    assert da.mean() > 0.003 and db.mean() > 0.003  # the robot, the rail and the ellipse are drawn
    moved = np.abs(a - b).max(axis=2) > 40
    assert moved[int(0.06 * a.shape[0]):int(0.75 * a.shape[0])].sum() > 200  # the two moments differ


def test_surface_mesh_samples_the_surface_and_skips_its_domain_boundary():
    """Vertices lie on the surface (a sphere of radius 0.2: |c| = 0.2); points outside the
    parametrization's domain (|u| >= pi/2) are left out of every face."""
    from conmech.contact.surfaces import sphere

    mesh = viewer.surface_mesh(sphere(0.2), (-np.pi / 2, np.pi / 2), (-np.pi, np.pi), n=(12, 16))
    V, F = mesh.vertices.astype(float), mesh.faces
    used = np.unique(F)
    assert np.allclose(np.linalg.norm(V[used], axis=1), 0.2, atol=1e-6)  # float32 storage
    half = V.shape[0] // 2  # two-sided: the second copy has the reversed faces
    assert F.shape[0] % 2 == 0 and F.shape[0] > 0
    assert np.array_equal(F[: F.shape[0] // 2][:, ::-1] + half, F[F.shape[0] // 2:])
    rows_at_poles = {0, 11}  # u = -pi/2 and pi/2 are outside the open domain
    assert not any((int(i) % half) // 16 in rows_at_poles for i in used)
