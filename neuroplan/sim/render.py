"""Off-screen rendering of a PyBullet client with the CPU TinyRenderer (works headless)."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import pybullet as pb

# Camera looking at the workspace in front of the robot (+x) from the front-left, slightly above,
# so the arm, the cube on the table and a box between them are all in view.
CAMERA_TARGET = (0.3, 0.0, 0.3)
CAMERA_DISTANCE = 1.7
CAMERA_YAW = 50.0  # degrees
CAMERA_PITCH = -25.0
FOV_DEG = 50.0


def render_rgb(cid: int, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8 RGB image of client ``cid``."""
    view = pb.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=CAMERA_TARGET,
        distance=CAMERA_DISTANCE,
        yaw=CAMERA_YAW,
        pitch=CAMERA_PITCH,
        roll=0.0,
        upAxisIndex=2,
        physicsClientId=cid,
    )
    proj = pb.computeProjectionMatrixFOV(
        fov=FOV_DEG, aspect=width / height, nearVal=0.05, farVal=10.0, physicsClientId=cid
    )
    _, _, rgba, _, _ = pb.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=pb.ER_TINY_RENDERER,
        lightDirection=(1.0, 1.0, 2.0),
        shadow=1,
        physicsClientId=cid,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def write_png(path: str | Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG (zlib only, no imaging library)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[row].tobytes() for row in range(h))  # filter type 0 per row

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 6))
        + chunk(b"IEND", b"")
    )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png)
