#!/usr/bin/env python3
"""Detects a model in every image of a folder and draws each pose.

    examples/python/detect_folder.py MODEL.scm CAMERA.yaml FRAMES/ OUT/

Prints one line per image (the pose x_cam = R @ X_object + t, or absent)
and writes OUT/<image>.png with the model's box and axes drawn by cv2.
"""

import pathlib
import sys

import cv2
import numpy as np

import siftcloud


def draw(image, detection, model, camera):
    lo, hi = model.bbox
    corners = np.array([[x, y, z] for x in (lo[0], hi[0])
                        for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    rvec, _ = cv2.Rodrigues(detection["R"])
    k = camera.matrix()
    dist = np.array(camera.distortion)
    pts, _ = cv2.projectPoints(corners, rvec, detection["t"], k, dist)
    pts = pts.reshape(-1, 2).astype(int)
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") == 1:  # Corners differing in one axis.
                cv2.line(image, tuple(pts[a]), tuple(pts[b]), (0, 255, 255), 2)
    cv2.drawFrameAxes(image, k, dist, rvec, detection["t"],
                      0.5 * float(np.min(hi - lo)))
    label = f'{detection["model"]}: {detection["inliers"]} inliers, ' \
            f'confidence {detection["confidence"]:.2f}'
    (w, h), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.7, 2)
    cv2.rectangle(image, (4, 4), (16 + w, 16 + h), (40, 40, 40), -1)
    cv2.putText(image, label, (10, 10 + h), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                (0, 255, 255), 2)


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    model_path, camera_path, frames, out = sys.argv[1:]
    model = siftcloud.load_model(model_path)
    camera = siftcloud.read_camera(camera_path)
    detector = siftcloud.Detector([model])
    pathlib.Path(out).mkdir(parents=True, exist_ok=True)
    for path in sorted(pathlib.Path(frames).iterdir()):
        image = cv2.imread(str(path))
        if image is None:
            continue  # Not an image.
        if (image.shape[1], image.shape[0]) != (camera.width, camera.height):
            sys.exit(f"{path}: {image.shape[1]}x{image.shape[0]}, but the "
                     f"camera is {camera.width}x{camera.height}")
        found = detector.detect(image, camera)
        if not found:
            print(f"{path.name}: absent")
        for d in found:
            print(f'{path.name}: {d["model"]} t = {np.round(d["t"], 2)}, '
                  f'confidence {d["confidence"]:.3f}')
            draw(image, d, model, camera)
        cv2.imwrite(str(pathlib.Path(out) / (path.stem + ".png")), image)


if __name__ == "__main__":
    main()
