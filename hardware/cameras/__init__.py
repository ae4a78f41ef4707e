"""Real cameras (each implements :class:`hardware.protocols.Camera`)."""

from hardware.cameras.base import CameraUnavailable, CaptureCamera, EndOfStream
from hardware.cameras.file_camera import FileCamera
from hardware.cameras.opencv_camera import OpenCVCamera
from hardware.cameras.spinnaker_camera import SpinnakerCamera

__all__ = [
    "CameraUnavailable",
    "CaptureCamera",
    "EndOfStream",
    "FileCamera",
    "OpenCVCamera",
    "SpinnakerCamera",
]
