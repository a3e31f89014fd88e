"""LaserNet LiDAR detection on the CPU, with a Laplace distribution over every box's corners."""

from typing import Any

import numpy
import numpy.typing

__version__: str

class Detections:
    """One sweep's detections, one row per object in every array, in score order."""

    class_ids: numpy.typing.NDArray[numpy.int32]  # (n,)
    class_names: list[str]
    scores: numpy.typing.NDArray[numpy.float32]  # (n,)
    centers: numpy.typing.NDArray[numpy.float32]  # (n, 2) x, y, sensor frame, metres
    headings: numpy.typing.NDArray[numpy.float32]  # (n,) radians, counter-clockwise from +x
    lengths: numpy.typing.NDArray[numpy.float32]  # (n,)
    widths: numpy.typing.NDArray[numpy.float32]  # (n,)
    corners: numpy.typing.NDArray[numpy.float32]  # (n, 4, 2) front-left, front-right, rear-right, rear-left
    corner_scales: numpy.typing.NDArray[numpy.float32]  # (n, 4, 2) Laplace scales along, across the heading
    covariances: numpy.typing.NDArray[numpy.float32]  # (n, 5, 5) of (x, y, heading, length, width)
    pose_covariances: numpy.typing.NDArray[numpy.float64]  # (n, 6, 6) ROS PoseWithCovariance layout
    pixels: numpy.typing.NDArray[numpy.int32]  # (n,) range-image pixels fused into each
    direction_probabilities: numpy.typing.NDArray[numpy.float32]  # (n,) heading points to the front; 0.5 without a pose
    tracks: numpy.typing.NDArray[numpy.int64]  # (n,) track ids, -1 without a pose
    times: dict[str, float]  # milliseconds: projection, network, decoding, clustering, nms, total
    points: dict[str, int]  # total, projected, cells_filled, dropped_not_finite, dropped_range, dropped_outside_view
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> dict[str, Any]: ...
    def to_dicts(self) -> list[dict[str, Any]]: ...
    def to_kitti(self, sensor_height: float = 1.73) -> list[str]: ...

class Detector:
    """A loaded model that turns sweeps into detections. One per thread; detect() releases the GIL."""

    def __init__(
        self,
        model: str,
        threads: int = 2,
        precision: str = "fp32",
        max_points: int = 1000000,
        calibrated: bool = True,
    ) -> None: ...
    def detect(
        self,
        points: numpy.ndarray,
        drop_nonfinite: bool = False,
        pose: tuple[float, float, float] | None = None,
        time: float | None = None,
    ) -> Detections:
        """points: C-contiguous float32 (N, 4) x, y, z, intensity (read in place), or a structured
        array with fields x, y, z (float32/64) and intensity, i or reflectivity (float32/64, or
        uint8/uint16 scaled to [0, 1]). pose (the sensor's x, y, yaw in a fixed frame) with time
        (the sweep's seconds): boxes face the way their tracks move."""
    def reset_motion(self) -> None:
        """Forgets the tracks of detect(pose=...): a new sequence."""
    @property
    def classes(self) -> list[str]: ...
    @property
    def last_input_address(self) -> int: ...

class RangeImage:
    """The model's projection of a sweep into its range image."""

    def __init__(self, model: str) -> None: ...
    def project(
        self, points: numpy.ndarray
    ) -> tuple[numpy.typing.NDArray[numpy.float32], numpy.typing.NDArray[numpy.int32]]: ...
    @property
    def shape(self) -> tuple[int, int]: ...

class Network:
    """The network alone: a (5, rows, columns) range image in, the raw head out."""

    def __init__(self, model: str, threads: int = 2, precision: str = "fp32") -> None: ...
    def run(self, image: numpy.typing.NDArray[numpy.float32]) -> numpy.typing.NDArray[numpy.float32]: ...
    @property
    def config_json(self) -> str: ...

def read_kitti_bin(path: str) -> numpy.typing.NDArray[numpy.float32]: ...
def read_pcd(path: str, intensity_scale: float = 1.0) -> numpy.typing.NDArray[numpy.float32]: ...
