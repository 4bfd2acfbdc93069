"""Multi-camera calibration files in and out: OpenCV FileStorage (YAML/JSON), plain JSON, Qualisys.

Every reader returns ``Camera`` objects in our conventions: world-to-camera ``(R, t)`` in
metres, OpenCV camera axes and ``K``/distortion exactly as ``cv2.projectPoints`` takes them.

Formats (``datasets/README.md`` shows examples):

- ``json``: plain JSON ``{"cameras": [{"name", "width", "height", "K" (3x3), "dist" (4, 5 or 8),
  "R" (3x3), "t" (3,) metres}]}``, world-to-camera.
- ``opencv``: an OpenCV FileStorage file (``.yaml``/``.yml``/``.xml``, or ``.json`` written by
  FileStorage) whose top-level maps ``cam0``, ``cam1``, ... each hold ``K`` (or
  ``camera_matrix``), ``dist`` (or ``distortion_coefficients``/``D``), ``R`` (3x3) or ``rvec``
  (Rodrigues), ``t`` (or ``T``/``tvec``) in metres, ``width``/``height`` (or
  ``image_width``/``image_height``).
- ``qualisys``: a QTM ``.qca.txt`` export (XML). Supported subset: ``cameras/camera`` elements
  (those with ``active="0"`` skipped), in file order, each with ``fov_video`` (left, top, right,
  bottom: the image is ``right - left + 1`` by ``bottom - top + 1`` pixels), ``intrinsic``
  (``focalLengthU/V``, ``centerPointU/V`` and ``skew`` in sensor sub-pixels, ``subpixels`` per
  pixel, default 64; the principal point is shifted by the video window's left/top;
  ``radialDistortion1-3`` and ``tangentalDistortion1-2`` are OpenCV's k1, k2, k3, p1, p2,
  unscaled) and ``transform`` (``x, y, z``: the camera centre, world millimetres; ``r11..r33``:
  the rows of the rotation from world to Qualisys camera axes, which look along -z with y up,
  so OpenCV's ``R = diag(1, -1, -1) @ [r_ij]``, the matrix first snapped to the nearest rotation
  since exports round it). Not supported: ``viewrotation`` (images are
  taken as recorded), binned video modes and ``fov_video_max`` rescaling.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import cv2
import numpy as np

from mvvbench.capture.camera import Camera
from mvvbench.capture.errors import CaptureError
from mvvbench.capture.format import camera_frame_id

FORMATS = ("json", "opencv", "qualisys")
_OPENCV_SUFFIXES = (".yaml", ".yml", ".xml", ".gz")
_QUALISYS_TO_OPENCV_AXES = np.diag([1.0, -1.0, -1.0])


def detect_format(path: Path) -> str:
    """``qualisys`` for ``*.qca.txt``, ``opencv`` for FileStorage suffixes, and for JSON: ``json``
    if it holds a ``cameras`` list, else ``opencv`` (FileStorage JSON)."""
    name = path.name.lower()
    if name.endswith(".qca.txt") or name.endswith(".qca"):
        return "qualisys"
    if name.endswith(_OPENCV_SUFFIXES):
        return "opencv"
    if name.endswith(".json"):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise CaptureError(f"calibration is not readable JSON: {error}", path=path) from None
        return "json" if isinstance(data, dict) and isinstance(data.get("cameras"), list) else "opencv"
    raise CaptureError("cannot tell the calibration format from the name; set calibration_format", path=path)


def load_calibration(path: str | Path, *, calibration_format: str = "auto", subpixels: float = 64.0) -> list[Camera]:
    """The cameras of a calibration file, in file order, named ``cam0``, ``cam1``, ...

    Args:
        path: the calibration file.
        calibration_format: ``auto`` (see ``detect_format``), ``json``, ``opencv`` or ``qualisys``.
        subpixels: Qualisys sensor sub-pixels per image pixel.
    """
    path = Path(path)
    if not path.is_file():
        raise CaptureError("calibration file does not exist", path=path)
    kind = detect_format(path) if calibration_format == "auto" else calibration_format
    readers = {"json": _read_json, "opencv": _read_opencv, "qualisys": lambda p: _read_qualisys(p, subpixels)}
    if kind not in readers:
        raise CaptureError(f"unknown calibration format {kind!r}; expected auto or one of {FORMATS}", path=path)
    cameras = readers[kind](path)
    if not cameras:
        raise CaptureError(f"no cameras in this {kind} calibration", path=path)
    return cameras


def _camera(path: Path, index: int, **fields: object) -> Camera:
    try:
        return Camera(
            camera_frame_id(index),
            np.asarray(fields["K"], dtype=np.float64).reshape(3, 3),
            np.asarray(fields["dist"], dtype=np.float64).reshape(-1),
            np.asarray(fields["R"], dtype=np.float64).reshape(3, 3),
            np.asarray(fields["t"], dtype=np.float64).reshape(3),
            int(fields["width"]),
            int(fields["height"]),
        )
    except (ValueError, TypeError) as error:
        raise CaptureError(f"camera {index}: {error}", path=path) from None


def _read_json(path: Path) -> list[Camera]:
    try:
        data = json.loads(path.read_text())
    except ValueError as error:
        raise CaptureError(f"calibration is not valid JSON: {error}", path=path) from None
    cameras = []
    for index, entry in enumerate(data.get("cameras", [])):
        missing = [k for k in ("K", "dist", "R", "t", "width", "height") if k not in entry]
        if missing:
            raise CaptureError(f"camera {index} lacks {missing}", path=path)
        cameras.append(_camera(path, index, **{k: entry[k] for k in ("K", "dist", "R", "t", "width", "height")}))
    return cameras


def write_json(path: str | Path, cameras: list[Camera]) -> Path:
    """Write ``cameras`` as the plain JSON format (exact: Python's float repr round-trips)."""
    path = Path(path)
    entries = [
        {
            "name": camera.name, "width": camera.width, "height": camera.height, "K": camera.K.tolist(),
            "dist": camera.dist.tolist(), "R": camera.R.tolist(), "t": camera.t.tolist(),
        }
        for camera in cameras
    ]  # fmt: skip
    path.write_text(json.dumps({"cameras": entries}, indent=1))
    return path


def _node(camera: cv2.FileNode, *names: str) -> cv2.FileNode | None:
    for name in names:
        node = camera.getNode(name)
        if not node.empty():
            return node
    return None


def _read_opencv(path: Path) -> list[Camera]:
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except cv2.error as error:
        raise CaptureError(f"OpenCV cannot parse this calibration: {error.err}", path=path) from None
    if not storage.isOpened():
        raise CaptureError("OpenCV cannot open this calibration file", path=path)
    root = storage.root()
    names = sorted((k for k in root.keys() if k.startswith("cam") and k[3:].isdigit()), key=lambda k: int(k[3:]))
    cameras = []
    for index, name in enumerate(names):
        if name != camera_frame_id(index):
            raise CaptureError(f"camera maps must be cam0, cam1, ... in sequence; found {names}", path=path)
        node = root.getNode(name)
        K = _node(node, "K", "camera_matrix")
        dist = _node(node, "dist", "distortion_coefficients", "D")
        R = _node(node, "R")
        rvec = _node(node, "rvec")
        t = _node(node, "t", "T", "tvec")
        width = _node(node, "width", "image_width")
        height = _node(node, "height", "image_height")
        if K is None or dist is None or t is None or width is None or height is None or (R is None and rvec is None):
            raise CaptureError(f"{name} needs K, dist, R or rvec, t, width and height", path=path)
        rotation = R.mat() if R is not None else cv2.Rodrigues(rvec.mat().reshape(3, 1))[0]
        cameras.append(
            _camera(path, index, K=K.mat(), dist=dist.mat(), R=rotation, t=t.mat(), width=width.real(), height=height.real())
        )
    storage.release()
    return cameras


def write_opencv(path: str | Path, cameras: list[Camera]) -> Path:
    """Write ``cameras`` as OpenCV FileStorage (format from the suffix: .yaml, .xml or .json)."""
    path = Path(path)
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    storage.write("camera_count", len(cameras))
    for index, camera in enumerate(cameras):
        storage.startWriteStruct(camera_frame_id(index), cv2.FileNode_MAP)
        storage.write("width", camera.width)
        storage.write("height", camera.height)
        storage.write("K", camera.K)
        storage.write("dist", camera.dist.reshape(1, -1))
        storage.write("R", camera.R)
        storage.write("t", camera.t.reshape(3, 1))
        storage.endWriteStruct()
    storage.release()
    return path


def _attribute(node: ElementTree.Element, key: str) -> float:
    return float(node.attrib[key])


def nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """The rotation closest to ``matrix`` (3, 3) in the Frobenius norm (exports round to ~6 digits)."""
    u, _, vt = np.linalg.svd(matrix)
    return u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt


def _read_qualisys(path: Path, subpixels: float) -> list[Camera]:
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as error:
        raise CaptureError(f"Qualisys calibration is not valid XML: {error}", path=path) from None
    elements = root.findall(".//cameras/camera")
    cameras = []
    for element in elements:
        if element.get("active", "1") == "0":
            continue
        serial = element.get("serial", "?")
        index = len(cameras)
        try:
            fov = element.find("fov_video")
            intrinsic = element.find("intrinsic")
            transform = element.find("transform")
            if intrinsic is None or transform is None:
                raise KeyError("intrinsic and transform elements")
            if fov is not None:
                left, top = _attribute(fov, "left"), _attribute(fov, "top")
                width = _attribute(fov, "right") - left + 1
                height = _attribute(fov, "bottom") - top + 1
            else:
                left = top = 0.0
                width = (_attribute(intrinsic, "sensorMaxU") - _attribute(intrinsic, "sensorMinU") + 1) / subpixels
                height = (_attribute(intrinsic, "sensorMaxV") - _attribute(intrinsic, "sensorMinV") + 1) / subpixels
            K = np.array([
                [_attribute(intrinsic, "focalLengthU") / subpixels, float(intrinsic.get("skew", 0)) / subpixels,
                 _attribute(intrinsic, "centerPointU") / subpixels - left],
                [0.0, _attribute(intrinsic, "focalLengthV") / subpixels, _attribute(intrinsic, "centerPointV") / subpixels - top],
                [0.0, 0.0, 1.0],
            ])  # fmt: skip
            dist = [
                _attribute(intrinsic, "radialDistortion1"), _attribute(intrinsic, "radialDistortion2"),
                _attribute(intrinsic, "tangentalDistortion1"), _attribute(intrinsic, "tangentalDistortion2"),
                float(intrinsic.get("radialDistortion3", 0)),
            ]  # fmt: skip
            rows = np.array([[_attribute(transform, f"r{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)])
            centre_m = np.array([_attribute(transform, axis) for axis in "xyz"]) / 1000.0
        except KeyError as error:
            raise CaptureError(f"Qualisys camera {serial} lacks {error.args[0]}", path=path) from None
        R = _QUALISYS_TO_OPENCV_AXES @ nearest_rotation(rows)
        cameras.append(_camera(path, index, K=K, dist=dist, R=R, t=-R @ centre_m, width=width, height=height))
    return cameras
