"""The Python module against the command-line tools, and its failures."""

import threading
import time

import cv2
import numpy as np
import pytest

import siftcloud


@pytest.fixture(scope="module")
def model(scene):
    return siftcloud.load_model(str(scene["model_path"]))


@pytest.fixture(scope="module")
def camera(scene):
    return siftcloud.read_camera(str(scene["frames"] / "camera.yaml"))


@pytest.fixture(scope="module")
def detector(model):
    return siftcloud.Detector([model])


def test_build_reports_progress_and_figures(scene, model):
    report = scene["report"]
    assert report["registered"] >= 40 and report["images"] == 48
    assert report["points"] == model.num_points > 100
    assert scene["model_path"].stat().st_size == report["model_bytes"]
    assert len(scene["progress"]) > 3
    assert all(isinstance(line, str) for line in scene["progress"])


def test_same_poses_as_scm_detect(scene, detector, camera):
    found = 0
    for path in scene["images"]:
        want = scene["cli"][path.name]
        got = detector.detect(cv2.imread(str(path)), camera)
        assert len(got) == len(want), path.name
        for g, w in zip(got, want):
            found += 1
            assert g["model"] == w["model"]
            assert g["inliers"] == w["inliers"]
            np.testing.assert_allclose(g["R"].ravel(), w["R"], atol=1e-9)
            np.testing.assert_allclose(g["t"], w["t"], rtol=1e-9, atol=1e-9)
            assert g["confidence"] == pytest.approx(w["confidence"], abs=1e-9)
            assert g["inlier_pixels"].shape == (g["inliers"], 2)
            r = g["R"]
            np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-9)
    assert found >= 4  # The frames show the object; most are found.


def found_frame(scene):
    """The first frame scm-detect found the object in."""
    return next(p for p in scene["images"] if scene["cli"][p.name])


def test_gray_bgr_and_crops_are_read_alike(scene, detector, camera):
    bgr = cv2.imread(str(found_frame(scene)))
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    a = detector.detect(bgr, camera)
    b = detector.detect(gray, camera)
    assert len(a) == len(b) == 1
    np.testing.assert_allclose(a[0]["t"], b[0]["t"])
    # A crop is a strided view: read in place, as its contiguous copy.
    big = np.zeros((bgr.shape[0] + 20, bgr.shape[1] + 40, 3), np.uint8)
    big[10:-10, 30:-10] = bgr
    view = big[10:-10, 30:-10]
    assert not view.flags["C_CONTIGUOUS"]
    c = detector.detect(view, camera)
    d = detector.detect(np.ascontiguousarray(view), camera)
    assert len(c) == len(d) == 1
    np.testing.assert_allclose(c[0]["t"], d[0]["t"])
    report = detector.detect_report(bgr, camera)
    assert report["num_features"] > 100 and "features" in report["timing_ms"]


def test_bad_input_raises(scene, model, detector, camera, tmp_path):
    bgr = cv2.imread(str(scene["images"][0]))
    with pytest.raises(TypeError, match="dtype"):
        detector.detect(bgr.astype(np.float32), camera)
    with pytest.raises(ValueError, match="dimensional"):
        detector.detect(bgr[None], camera)
    with pytest.raises(ValueError, match="channels"):
        detector.detect(np.zeros((48, 64, 2), np.uint8), camera)
    with pytest.raises(ValueError, match="contiguous"):
        detector.detect(bgr.transpose(1, 0, 2), camera)
    with pytest.raises(ValueError, match="empty"):
        detector.detect(np.zeros((0, 64), np.uint8), camera)
    # Another aspect ratio: no rescaling gives the intrinsics.
    with pytest.raises(RuntimeError, match="aspect"):
        detector.detect(bgr[:, :400], camera)
    # Another size of the same aspect: the camera is rescaled.
    half = cv2.resize(bgr, (bgr.shape[1] // 2, bgr.shape[0] // 2))
    assert isinstance(detector.detect(half, camera), list)
    assert detector.detect(np.zeros((480, 640), np.uint8), camera) == []
    missing = tmp_path / "none.scm"
    with pytest.raises(RuntimeError, match="none.scm"):
        siftcloud.load_model(str(missing))
    garbage = tmp_path / "bad.scm"
    garbage.write_bytes(b"garbage")
    with pytest.raises(RuntimeError, match="bad.scm"):
        siftcloud.load_model(str(garbage))
    with pytest.raises(ValueError, match="no models"):
        siftcloud.Detector([])
    with pytest.raises(ValueError, match="first_octave"):
        siftcloud.Detector([model], first_octave=7)
    with pytest.raises(ValueError, match="coarse_first"):
        siftcloud.Detector([model], coarse_first="sometimes")
    with pytest.raises(TypeError):
        siftcloud.Detector([model], min_confidnce=0.9)
    with pytest.raises(ValueError):
        siftcloud.Camera(-1, 600, 320, 240, 640, 480)
    with pytest.raises((RuntimeError, ValueError), match="nowhere"):
        siftcloud.build(str(tmp_path / "nowhere"), str(tmp_path / "m.scm"))
    assert not (tmp_path / "m.scm").exists()


def test_catalog_names_models(scene, workdir, camera):
    manifest = workdir / "catalog.json"
    manifest.write_text('{"catalog": 1, "objects": [{"name": "box", "id": 7, '
                        f'"model": "{scene["model_path"]}"}}]}}')
    models = siftcloud.load_catalog(str(manifest))
    assert [(m.name, m.object_id) for m in models] == [("box", 7)]
    got = siftcloud.Detector(models).detect(
        cv2.imread(str(found_frame(scene))), camera)
    assert [d["model"] for d in got] == ["box"]


def test_detection_releases_the_gil(scene, detector, camera):
    frames = [cv2.imread(str(p)) for p in scene["images"]]
    assert sum(1 for f in scene["cli"].values() if f) >= 4
    serial = [detector.detect(f, camera) for f in frames]
    # Two threads sharing the detector: the same answers as one after another.
    results = [None] * len(frames)

    def work(indices):
        for i in indices:
            results[i] = detector.detect(frames[i], camera)

    threads = [threading.Thread(target=work, args=(range(k, len(frames), 2),))
               for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(serial, results):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x["t"], y["t"])
    # While a long detection runs in a thread, Python code runs here
    # without a pause as long as that detection: it could not if the
    # detection held the GIL.
    big = np.tile(cv2.imread(str(found_frame(scene))), (3, 3, 1))
    wide = siftcloud.Camera(camera.fx, camera.fy, camera.cx, camera.cy,
                            big.shape[1], big.shape[0])
    # The finest octave of a 1920x1440 frame: a detection of ~0.3 s.
    finest = siftcloud.Detector([detector_model(scene)], first_octave=-1)
    start = time.perf_counter()
    finest.detect(big, wide)
    alone = time.perf_counter() - start
    def after_a_pause():  # So that the loop below runs before it starts.
        time.sleep(0.05)
        finest.detect(big, wide)

    t = threading.Thread(target=after_a_pause)
    t.start()
    last, longest = time.perf_counter(), 0.0
    while t.is_alive():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    t.join()
    print(f"detection {alone:.4f} s, longest pause here {longest:.4f} s")
    assert alone > 0.1
    assert longest < 0.25 * alone


def detector_model(scene):
    return siftcloud.load_model(str(scene["model_path"]))


def test_tracker_follows_a_sequence(scene, detector, camera):
    tracker = siftcloud.SequenceTracker(detector)
    frame = cv2.imread(str(found_frame(scene)))
    first = tracker.next(frame, camera)
    assert len(first) == 1
    again = tracker.next(frame, camera)  # The same frame: tracked.
    assert len(again) == 1
    assert again[0]["tracked"] or again[0]["flow"]
    np.testing.assert_allclose(again[0]["t"], first[0]["t"], rtol=0.01)
    assert tracker.flow_frames + tracker.detector_frames == 2
    tracker.reset()
    assert len(tracker.next(frame, camera)) == 1
