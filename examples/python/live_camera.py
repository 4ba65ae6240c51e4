#!/usr/bin/env python3
"""Tracks a model live from a camera (or a video file) and shows it.

    examples/python/live_camera.py MODEL.scm CAMERA.yaml [DEVICE_OR_VIDEO]

DEVICE_OR_VIDEO: a camera index (default 0) or a video file. Keys: q or
Esc quits, space pauses, s saves the frame shown.
"""

import sys
import time

import cv2

import siftcloud


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    source = sys.argv[3] if len(sys.argv) == 4 else "0"
    capture = cv2.VideoCapture(int(source) if source.isdigit() else source)
    if not capture.isOpened():
        sys.exit(f"{source}: cannot open it as a camera or a video")
    model = siftcloud.load_model(sys.argv[1])
    camera = siftcloud.read_camera(sys.argv[2])
    detector = siftcloud.Detector([model])
    tracker = siftcloud.SequenceTracker(detector)
    paused, saved = False, 0
    while True:
        if not paused:
            ok, frame = capture.read()
            if not ok:
                break
            start = time.perf_counter()
            found = tracker.next(frame, camera)
            ms = 1000 * (time.perf_counter() - start)
            for d in found:
                for x, y in d["inlier_pixels"]:
                    cv2.circle(frame, (int(x), int(y)), 2, (0, 255, 0), -1)
            state = ", ".join(f'{d["model"]} {d["confidence"]:.2f}'
                              for d in found) or "not found"
            cv2.putText(frame, f"{state}  {ms:.0f} ms", (10, 25),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 255, 255), 2)
            cv2.imshow("siftcloud", frame)
        key = cv2.waitKey(1 if not paused else 50) & 0xFF
        if key in (ord("q"), 27):
            break
        if key == ord(" "):
            paused = not paused
        if key == ord("s"):
            cv2.imwrite(f"siftcloud_{saved:04d}.png", frame)
            saved += 1


if __name__ == "__main__":
    main()
