"""MCAP capture format: cameras, writer, reader with random access and validation, importers."""

from __future__ import annotations

import importlib

_EXPORTS = {
    "open_capture": "reader",
    "Capture": "reader",
    "Frame": "reader",
    "PoseArrays": "reader",
    "CaptureWriter": "writer",
    "CaptureError": "errors",
    "ValidationReport": "validation",
    "CaptureMetadata": "format",
    "FramePose": "format",
    "FrameLabel": "format",
    "Camera": "camera",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    # Lazy, so that importing one submodule (or the CLI) does not load mcap and protobuf.
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"mvvbench.capture.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'mvvbench.capture' has no attribute {name!r}")
