"""The HTML recording: written headlessly, self-contained, with the animation; rendered."""

import base64
import os
import shutil
import signal
import subprocess
import tempfile

import pytest

from conftest import drop_scenario


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from fall_diagram.simulate import run

    out = tmp_path_factory.mktemp("rec")
    s = drop_scenario(0.6)
    s.recording.enabled = True
    result = run(s, "stiff", out)
    return out, result


def test_outputs_written(recorded):
    out, result = recorded
    for name in ("metrics.json", "log.npz", "recording.html"):
        assert (out / name).is_file(), name


def meshcat_commands(html: str) -> list[bytes]:
    """The msgpack commands that Drake's StaticHtml inlines as base64 data: URLs."""
    marker = "data:application/octet-binary;base64,"
    return [base64.b64decode(chunk.split('"', 1)[0]) for chunk in html.split(marker)[1:]]


def test_html_is_self_contained_with_animation(recorded):
    out, result = recorded
    html = (out / "recording.html").read_text()
    commands = meshcat_commands(html)
    robot_links = [c for c in commands if b"set_object" in c and b"/hrp4/" in c]
    assert len(robot_links) >= 20  # the robot's geometry is inlined
    animations = [c for c in commands if c.startswith(b"\x83") and b"set_animation" in c]
    assert len(animations) == 1
    # the animation holds tracks for the robot's links over the whole run
    assert animations[0].count(b"/drake/visualizer/hrp4/") >= 20
    # and the contact-force arrows of the touchdown at 0.45 s (Drake's ContactVisualizer)
    assert b"/drake/contact_forces/" in animations[0]
    # no external resources needed: no script loaded from a server
    assert 'src="http' not in html


def _screenshot(chromium: str, url: str, shot, wait_ms: int, timeout_s: float) -> str:
    """One headless Chromium screenshot; returns the tail of its stderr.

    The page is given `wait_ms` of wall-clock time (``--timeout``) rather than a virtual-time
    budget: in CI, ``--virtual-time-budget`` once never expired and hung the test for 120 s.
    The whole process group is killed if Chromium outlives `timeout_s`.
    """
    cmd = [
        chromium, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-dev-shm-usage", f"--user-data-dir={tempfile.mkdtemp()}",
        "--window-size=800,600", f"--timeout={wait_ms}", f"--screenshot={shot}", url,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        return f"timed out after {timeout_s} s; " + err.decode(errors="replace")[-600:]
    return err.decode(errors="replace")[-600:]


def test_html_renders_in_headless_chromium(recorded, tmp_path):
    """Renders the recording with WebGL (SwiftShader) and checks the robot is drawn."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium is not installed (Debian package 'chromium'); render not checked")
    out, _ = recorded
    url = (out / "recording.html").resolve().as_uri()
    shot = tmp_path / "shot.png"
    log = ""
    for attempt in range(2):  # one retry: a cold Chromium start on a loaded CI machine is slow
        log = _screenshot(chromium, url, shot, wait_ms=6000 + 6000 * attempt, timeout_s=90)
        if shot.is_file():
            break
    assert shot.is_file(), f"chromium wrote no screenshot: {log}"
    from PIL import Image

    image = Image.open(shot).convert("RGB")
    colors = image.getcolors(maxcolors=1 << 20)
    assert colors is not None and len(colors) > 50, "screenshot looks blank"
    # the robot's white and blue links are drawn: strongly blue pixels exist (the background
    # and the floor are grey)
    blue = sum(n for n, (r, g, b) in colors if b > 150 and b > r + 60 and b > g + 30)
    assert blue > 30, f"no robot in the screenshot (blue pixels: {blue})"


def test_the_camera_turns_until_no_box_hides_the_robot():
    """The wall of fall_wall.yaml stands between the default camera and the robot; the
    recording's camera is turned until every line of sight to the robot is clear."""
    from pathlib import Path

    import numpy as np

    from fall_diagram.config import BoxConfig
    from fall_diagram.diagram import (
        CAMERA_SIGHT_HEIGHTS,
        camera_position,
        segment_hits_box,
    )
    from fall_diagram.scenario import load_scenario

    s = load_scenario(Path(__file__).parents[1] / "scenarios" / "fall_wall.yaml")
    base = np.array([*s.initial.base_xy, s.environment.floor_height])
    offset = np.array(s.recording.camera_offset)
    wall = s.environment.boxes[0]
    assert segment_hits_box(base + offset, base + [0, 0, CAMERA_SIGHT_HEIGHTS[0]], wall)
    camera = camera_position(base, offset, [wall])
    assert not np.allclose(camera, base + offset)
    assert np.isclose(np.linalg.norm(camera - base), np.linalg.norm(offset))  # turned only
    for h in CAMERA_SIGHT_HEIGHTS:
        assert not segment_hits_box(camera, base + [0, 0, h], wall)
    # off: the offset as given
    assert np.allclose(camera_position(base, offset, [wall], clear_of_boxes=False), base + offset)
    # the slab test against sampling the segment, on a turned and tilted box
    box = BoxConfig(center=[1.0, 0.5, 0.8], rpy=[0.3, -0.2, 0.7], size=[0.4, 1.0, 0.6])
    from pydrake.math import RigidTransform, RollPitchYaw

    X_BW = RigidTransform(RollPitchYaw(box.rpy), box.center).inverse()
    rng = np.random.default_rng(0)
    hits, missed_grazes = 0, 0
    for _ in range(300):
        a, b = rng.uniform(-1.0, 3.0, 3), rng.uniform(-1.0, 3.0, 3)
        inside = [np.all(np.abs(X_BW @ (a + t * (b - a))) <= 0.5 * np.array(box.size))
                  for t in np.linspace(0.0, 1.0, 2001)]
        slab = segment_hits_box(a, b, box)
        # the samples can miss a graze of a corner (the slab test sees it), never the reverse
        assert slab or not any(inside), (a, b)
        missed_grazes += slab and not any(inside)
        hits += any(inside)
    assert hits > 10 and missed_grazes <= 2  # the draw exercised both cases
