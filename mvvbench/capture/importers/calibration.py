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
import re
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
_ROTATION_TOLERANCE = 1e-6  # |R R^T - I|, as Camera's own check
_QUALISYS_ROUNDING = 1e-3  # QTM rounds its rotation rows (snapped to the nearest rotation); more is no rotation


def detect_format(path: Path) -> str:
    """``qualisys`` for ``*.qca.txt``, ``opencv`` for FileStorage suffixes, and for JSON: ``json``
    if it holds a ``cameras`` key, else ``opencv`` (FileStorage JSON); a JSON file whose root is not
    an object is neither."""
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
        if not isinstance(data, dict):
            raise CaptureError(
                f'calibration JSON must be an object ({{"cameras": [...]}} or OpenCV\'s cam0, cam1, ... maps), not a {type(data).__name__}',
                path=path,
            )
        return "json" if "cameras" in data else "opencv"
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


def _camera(path: Path, index: int, *, label: str | None = None, **fields: object) -> Camera:
    """Camera ``index`` (``cam<index>``) from its file fields, refused with a ``CaptureError`` naming
    the camera (``label``: how the file names it, default ``camera <index>``) and the field when a
    value is missing its shape, not finite or degenerate (:func:`_check_fields`)."""
    label = label or f"camera {index}"
    values: dict[str, np.ndarray] = {}
    for name, shape in (("K", (3, 3)), ("dist", (-1,)), ("R", (3, 3)), ("t", (3,)), ("width", ()), ("height", ())):
        try:
            values[name] = np.asarray(fields[name], dtype=np.float64).reshape(shape)
        except (ValueError, TypeError) as error:
            raise CaptureError(f"{label}: {name}: {error}", path=path) from None
    problem = _check_fields(**values)
    if problem:
        raise CaptureError(f"{label}: {problem}", path=path)
    try:
        return Camera(
            camera_frame_id(index), values["K"], values["dist"], values["R"], values["t"], int(values["width"]), int(values["height"])
        )
    except ValueError as error:
        raise CaptureError(f"{label}: {error}", path=path) from None


def _check_fields(*, K: np.ndarray, dist: np.ndarray, R: np.ndarray, t: np.ndarray, width: np.ndarray, height: np.ndarray) -> str | None:
    """What is wrong with one camera's values, or None: every number finite; ``K`` (3, 3) pixels with
    ``fx, fy > 0`` and last row ``[0, 0, 1]``; ``R`` (3, 3) a rotation; width and height positive integers."""
    for name, values in (("K", K), ("dist", dist), ("R", R), ("t", t)):
        bad = ~np.isfinite(values)
        if bad.any():
            return f"{name} holds a non-finite value ({values[bad].flat[0]}); a calibration needs finite numbers"
    for name, value in (("fx", K[0, 0]), ("fy", K[1, 1])):
        if value <= 0:
            return f"K: focal length {name} = {value:g} must be positive"
    if not np.array_equal(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0:
        return f"K is not a camera matrix (it must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]), got {K.tolist()}"
    orthogonality = float(np.abs(R @ R.T - np.eye(3)).max())
    determinant = float(np.linalg.det(R))
    if orthogonality > _ROTATION_TOLERANCE or determinant < 0:
        return f"R is not a rotation (|R R^T - I| = {orthogonality:.3g}, det R = {determinant:.6g})"
    for name, value in (("width", width), ("height", height)):
        if not (np.isfinite(value) and value >= 1 and value == np.floor(value)):
            return f"{name} = {float(value):g} must be a positive whole number of pixels"
    return None


def _read_json(path: Path) -> list[Camera]:
    try:
        data = json.loads(path.read_text())
    except ValueError as error:
        raise CaptureError(f"calibration is not valid JSON: {error}", path=path) from None
    entries = data.get("cameras") if isinstance(data, dict) else None
    if not isinstance(entries, list) or not all(isinstance(entry, dict) for entry in entries):
        raise CaptureError(
            'calibration JSON must be {"cameras": [{"K": ..., "dist": ..., "R": ..., "t": ..., "width": ..., "height": ...}, ...]}',
            path=path,
        )
    cameras = []
    for index, entry in enumerate(entries):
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
            "name": camera.name,
            "width": camera.width,
            "height": camera.height,
            "K": camera.K.tolist(),
            "dist": camera.dist.tolist(),
            "R": camera.R.tolist(),
            "t": camera.t.tolist(),
        }
        for camera in cameras
    ]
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
    except (cv2.error, SystemError) as error:  # OpenCV's Python binding wraps its parse errors in SystemError
        raise CaptureError(f"OpenCV cannot parse this calibration: {_opencv_reason(error)}", path=path) from None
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
        if R is None and (rvec.mat() is None or rvec.mat().size != 3):
            raise CaptureError(f"{name}: rvec must be a matrix of 3 numbers (Rodrigues)", path=path)
        rotation = R.mat() if R is not None else cv2.Rodrigues(rvec.mat().reshape(3, 1))[0]
        cameras.append(
            _camera(path, index, label=name, K=K.mat(), dist=dist.mat(), R=rotation, t=t.mat(), width=width.real(), height=height.real())
        )
    storage.release()
    return cameras


def _opencv_reason(error: BaseException) -> str:
    """An OpenCV FileStorage parse error as ``line N: what`` (its text names the file and line)."""
    cause = error if isinstance(error, cv2.error) else error.__cause__ or error.__context__
    text = str(getattr(cause, "msg", None) or cause or error)
    found = re.search(r"'[^']*\((\d+)\): ([^']*)'", text)
    if found:
        return f"line {found.group(1)}: {found.group(2).strip()}"
    return getattr(cause, "err", None) or " ".join(text.split())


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
            K = np.array(
                [
                    [
                        _attribute(intrinsic, "focalLengthU") / subpixels,
                        float(intrinsic.get("skew", 0)) / subpixels,
                        _attribute(intrinsic, "centerPointU") / subpixels - left,
                    ],
                    [0.0, _attribute(intrinsic, "focalLengthV") / subpixels, _attribute(intrinsic, "centerPointV") / subpixels - top],
                    [0.0, 0.0, 1.0],
                ]
            )
            dist = [
                _attribute(intrinsic, "radialDistortion1"),
                _attribute(intrinsic, "radialDistortion2"),
                _attribute(intrinsic, "tangentalDistortion1"),
                _attribute(intrinsic, "tangentalDistortion2"),
                float(intrinsic.get("radialDistortion3", 0)),
            ]
            rows = np.array([[_attribute(transform, f"r{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)])
            centre_m = np.array([_attribute(transform, axis) for axis in "xyz"]) / 1000.0
        except KeyError as error:
            raise CaptureError(f"Qualisys camera {serial} lacks {error.args[0]}", path=path) from None
        except ValueError as error:
            raise CaptureError(f"Qualisys camera {serial}: {error}", path=path) from None
        label = f"Qualisys camera {serial}"
        if not np.isfinite(rows).all() or np.abs(rows @ rows.T - np.eye(3)).max() > _QUALISYS_ROUNDING:
            raise CaptureError(f"{label}: transform r11..r33 is not a rotation (finite, orthonormal rows), got {rows.tolist()}", path=path)
        R = _QUALISYS_TO_OPENCV_AXES @ nearest_rotation(rows)
        cameras.append(_camera(path, index, label=label, K=K, dist=dist, R=R, t=-R @ centre_m, width=width, height=height))
    return cameras
