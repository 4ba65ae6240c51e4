"""siftcloud: find a known object in an image and measure its 6-DoF pose.

A model file (.scm, built by scm-build or siftcloud.build) holds the
object's 3D points with SIFT descriptors; a Detector finds one or more
models in images given as numpy arrays (as cv2 reads them) and returns
each detection's pose x_cam = R @ X_object + t.

    import cv2, siftcloud
    model = siftcloud.load_model("mug.scm")
    camera = siftcloud.read_camera("calib.yaml")
    detector = siftcloud.Detector([model])
    for d in detector.detect(cv2.imread("frame.png"), camera):
        print(d["model"], d["R"], d["t"], d["confidence"])
"""

from ._siftcloud import (
    Camera,
    Detector,
    Model,
    SequenceTracker,
    build,
    load_catalog,
    load_model,
    read_camera,
)

__all__ = [
    "Camera",
    "Detector",
    "Model",
    "SequenceTracker",
    "build",
    "load_catalog",
    "load_model",
    "read_camera",
]
