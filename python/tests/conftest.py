"""Fixtures: a small rendered object, its model built through siftcloud.build,
test frames, and scm-detect's answers on them (the tools from SCM_BUILD_DIR)."""

import json
import os
import pathlib
import subprocess

import pytest

BUILD = pathlib.Path(os.environ.get("SCM_BUILD_DIR", "build")).resolve()


def tool(*parts):
    path = BUILD.joinpath(*parts)
    if not path.exists():
        pytest.fail(f"{path} not built (set SCM_BUILD_DIR)")
    return str(path)


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("siftcloud")


@pytest.fixture(scope="session")
def scene(workdir):
    """Training photos, the model (built from Python, progress recorded),
    frames and scm-detect's JSON Lines on them."""
    import siftcloud

    synth = tool("tests", "synth", "scm-synth")
    photos = workdir / "photos"
    subprocess.run([synth, "turntable", "--out", str(photos), "--views", "24",
                    "--elevations", "25", "55", "--masks", "--seed", "3"],
                   check=True, capture_output=True)
    frames = workdir / "frames"
    subprocess.run([synth, "frames", "--out", str(frames), "--count", "6",
                    "--negatives", "1", "--seed", "4"],
                   check=True, capture_output=True)
    lines = []
    model_path = workdir / "box.scm"
    report = siftcloud.build(str(photos), str(model_path),
                             camera=str(photos / "camera.yaml"),
                             masks=str(photos / "masks"),
                             progress=lines.append)
    jsonl = workdir / "cli.jsonl"
    subprocess.run([tool("detector", "scm-detect"), "--model", str(model_path),
                    "--camera", str(frames / "camera.yaml"), "--input",
                    str(frames), "--jsonl", str(jsonl)],
                   check=True, capture_output=True)
    cli = {}
    for line in jsonl.read_text().splitlines():
        record = json.loads(line)
        cli[pathlib.Path(record["frame"]).name] = record["detections"]
    images = sorted(p for p in frames.iterdir() if p.suffix == ".png")
    return {
        "model_path": model_path,
        "report": report,
        "progress": lines,
        "frames": frames,
        "images": images,
        "cli": cli,
    }
