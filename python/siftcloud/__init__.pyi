# Type stubs of the compiled module (siftcloud._siftcloud).
from typing import Callable, List, Optional, Tuple, TypedDict

import numpy as np
import numpy.typing as npt

class Detection(TypedDict):
    model: str
    model_index: int
    R: npt.NDArray[np.float64]  # 3 x 3: x_cam = R @ X_object + t
    t: npt.NDArray[np.float64]  # 3, model units
    quaternion_wxyz: npt.NDArray[np.float64]
    score: float
    confidence: float  # P(within 5 degrees and 5% of the distance)
    inliers: int
    matches: int
    gated: int
    reproj_px: float
    rotation_std_deg: float
    translation_std_ratio: float
    surface_support: float  # cells of the predicted surface with keypoints; -1: not measured
    guided: bool
    tracked: bool
    flow: bool
    inlier_pixels: npt.NDArray[np.float32]  # N x 2

class Report(TypedDict):
    detections: List[Detection]
    num_features: int
    timing_ms: dict[str, float]

class BuildReport(TypedDict):
    images: int
    registered: int
    points: int
    views: int
    mean_track_length: float
    mean_reproj_error_px: float
    model_bytes: int
    seconds: float
    units: str
    scale_source: str
    workspace: str

class Camera:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: List[float]
    def __init__(
        self,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        distortion: Tuple[float, float, float, float, float] = ...,
    ) -> None: ...
    def matrix(self) -> npt.NDArray[np.float64]: ...

def read_camera(path: str) -> Camera: ...

class Model:
    @property
    def name(self) -> str: ...
    @property
    def object_id(self) -> int: ...
    @property
    def num_points(self) -> int: ...
    @property
    def num_views(self) -> int: ...
    @property
    def units(self) -> str: ...
    @property
    def bbox(self) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...

def load_model(path: str) -> Model: ...
def load_catalog(path: str) -> List[Model]: ...

class Detector:
    def __init__(
        self,
        models: List[Model],
        *,
        min_confidence: float = 0.5,
        max_instances: int = 1,
        ratio: float = 0.8,
        coarse_first: str = "auto",
        first_octave: Optional[int] = None,
        gating: bool = True,
        guided: bool = True,
    ) -> None: ...
    def detect(self, image: npt.NDArray, camera: Camera) -> List[Detection]: ...
    def detect_report(self, image: npt.NDArray, camera: Camera) -> Report: ...

class SequenceTracker:
    def __init__(self, detector: Detector) -> None: ...
    def next(self, image: npt.NDArray, camera: Camera) -> List[Detection]: ...
    def reset(self) -> None: ...
    @property
    def flow_frames(self) -> int: ...
    @property
    def detector_frames(self) -> int: ...

def build(
    images: str,
    out: str,
    *,
    camera: str = "",
    masks: str = "",
    name: str = "",
    force: bool = False,
    progress: Optional[Callable[[str], None]] = None,
) -> BuildReport: ...
