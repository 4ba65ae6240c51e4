"""scm-detect --show under a virtual display (Xvfb): the window shows the
overlay that --overlay writes for the same frame, and q, the end of the
input and a missing display behave."""

import json
import os
import pathlib
import shutil
import subprocess
import time

import cv2
import numpy as np
import pytest

from conftest import tool


def read_xwd(path):
    """An XWD screen dump (Xvfb -fbdir) as a BGR image."""
    data = path.read_bytes()
    header = np.frombuffer(data, ">u4", count=25)
    size, width, height = int(header[0]), int(header[4]), int(header[5])
    bits, per_line, colours = int(header[11]), int(header[12]), int(header[19])
    assert bits == 32, f"expected a 32-bit screen, got {bits}"
    pixels = np.frombuffer(data, np.uint8, count=per_line * height,
                           offset=size + 12 * colours)
    return pixels.reshape(height, per_line)[:, :4 * width] \
        .reshape(height, width, 4)[:, :, :3].copy()


@pytest.fixture(scope="module")
def display(tmp_path_factory):
    """A virtual screen and the file its frame buffer is mapped to."""
    if not shutil.which("Xvfb"):
        pytest.fail("Xvfb is missing (scripts/setup.sh installs xvfb)")
    fb = tmp_path_factory.mktemp("fb")
    for number in range(91, 120):
        if pathlib.Path(f"/tmp/.X11-unix/X{number}").exists():
            continue
        server = subprocess.Popen(
            ["Xvfb", f":{number}", "-screen", "0", "1280x1024x24", "-fbdir",
             str(fb), "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(50):
            if (fb / "Xvfb_screen0").exists() and \
                    pathlib.Path(f"/tmp/.X11-unix/X{number}").exists():
                break
            time.sleep(0.1)
        if server.poll() is None:
            yield f":{number}", fb / "Xvfb_screen0"
            server.terminate()
            server.wait()
            return
    pytest.fail("no free display number for Xvfb")


def shown_frames(scene, count):
    """A folder of the first frames the object was found in."""
    names = [p for p in scene["images"] if scene["cli"][p.name]][:count]
    folder = scene["frames"].parent / f"show_{count}"
    folder.mkdir(exist_ok=True)
    for p in names:
        target = folder / p.name
        if not target.exists():
            target.symlink_to(p)
    return folder


def detect(scene, frames, *extra, env=None):
    return subprocess.Popen(
        [tool("detector", "scm-detect"), "--model", str(scene["model_path"]),
         "--camera", str(scene["frames"] / "camera.yaml"), "--input",
         str(frames), "--jsonl", os.devnull, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def test_window_shows_the_overlay(scene, display, tmp_path):
    name, screen = display
    frames = shown_frames(scene, 1)
    overlay = tmp_path / "overlay"
    env = dict(os.environ, DISPLAY=name)
    run = detect(scene, frames, "--show", "--show-wait", "4000", "--overlay",
                 str(overlay), env=env)
    raw = cv2.imread(str(next(frames.iterdir())))
    drawn, crop = None, None
    deadline = time.monotonic() + 60
    while run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.25)
        pngs = sorted(overlay.glob("*.png"))
        if not pngs:
            continue
        if drawn is None:
            drawn = cv2.imread(str(pngs[0]))
        shot = read_xwd(screen)
        found = cv2.matchTemplate(shot, drawn, cv2.TM_CCOEFF_NORMED)
        _, best, _, (x, y) = cv2.minMaxLoc(found)
        if best > 0.95:
            crop = shot[y:y + drawn.shape[0], x:x + drawn.shape[1]]
            break
    out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    assert drawn is not None, "no overlay written"
    assert crop is not None, "the frame is not on the screen"
    # The overlay, pixel for pixel (the box, axes, inliers and label that
    # the frame itself lacks).
    to_drawn = np.abs(crop.astype(int) - drawn).mean()
    to_raw = np.abs(crop.astype(int) - raw).mean()
    assert to_drawn < 1.0 and to_drawn < 0.2 * to_raw, (to_drawn, to_raw)
    assert "1 frames" in err


def test_no_display_is_a_clear_error(scene):
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    run = detect(scene, shown_frames(scene, 1), "--show", env=env)
    out, err = run.communicate(timeout=60)
    assert run.returncode == 1
    assert "needs a display" in err


def test_model_picture(scene, tmp_path):
    """scm-info --picture on the module's model: a readable PNG of three
    panels with the points drawn."""
    picture = tmp_path / "model.png"
    run = subprocess.run([tool("common", "scm-info"), str(scene["model_path"]),
                          "--picture", str(picture)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    image = cv2.imread(str(picture))
    assert image is not None and image.shape[1] == 3 * 480
    panel = image[30:470, 10:470]
    assert (np.abs(panel.astype(int) - 32).sum(axis=2) > 30).sum() > 500


def test_realtime_video_drops_what_the_detector_has_no_time_for(scene,
                                                                 tmp_path):
    """--realtime plays a video at its rate: at 60 frames/s the detector
    (tens of ms a frame) cannot keep up; the frames it skips are counted in
    the next line, and every frame is accounted for."""
    frames = [cv2.imread(str(p)) for p in scene["images"]]
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 60,
                             (frames[0].shape[1], frames[0].shape[0]))
    count = 0
    for _ in range(4):
        for f in frames:
            writer.write(f)
            count += 1
    writer.release()
    lines = tmp_path / "live.jsonl"
    run = subprocess.run(
        [tool("detector", "scm-detect"), "--model", str(scene["model_path"]),
         "--camera", str(scene["frames"] / "camera.yaml"), "--input",
         str(video), "--realtime", "--jsonl", str(lines)],
        capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    records = [json.loads(line) for line in lines.read_text().splitlines()]
    previous, skipped = -1, 0
    for r in records:
        index = int(r["frame"])
        assert r.get("skipped", 0) == index - previous - 1, r
        skipped += r.get("skipped", 0)
        previous = index
    assert previous == count - 1
    assert len(records) + skipped == count
    assert skipped >= 1
    assert "skipped" in run.stderr
    # A folder has no frame rate: a usage error.
    folder = subprocess.run(
        [tool("detector", "scm-detect"), "--model", str(scene["model_path"]),
         "--camera", str(scene["frames"] / "camera.yaml"), "--input",
         str(scene["frames"]), "--realtime"],
        capture_output=True, text=True, timeout=60)
    assert folder.returncode == 2
    assert "--realtime needs a video" in folder.stderr
