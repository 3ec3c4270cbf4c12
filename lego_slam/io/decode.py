"""Serialised ROS messages → numpy, straight from the bytes: header stamps, laser scans, images.

These functions read what the kit needs without building rosbags message
objects where that is worth it (LaserScan, image headers), and turn image
messages into arrays.  Each validates the layout and refuses (None or
``ValueError``) rather than misread.
"""

from __future__ import annotations

import struct

import numpy as np


def header_stamp_from_raw(raw: bytes | memoryview, *, cdr: bool = True) -> float:
    """Header stamp (s) of a serialised message that starts with a ``std_msgs/Header``.

    CDR (ROS 2): 4-byte encapsulation, then ``int32 sec``, ``uint32 nanosec``.
    ROS 1: ``uint32 seq``, then ``uint32 sec``, ``uint32 nsec``.  Both put the
    seconds at byte 4; the CDR encapsulation says the byte order.
    """
    big = cdr and raw[0] == 0 and raw[1] == 0  # CDR_BE; ROS 1 and CDR_LE are little-endian
    sec, nsec = struct.unpack_from(">iI" if big else "<iI", raw, 4)
    return sec + nsec * 1e-9


def fast_laserscan(raw, *, cdr: bool = True):
    """Parse a serialised ``sensor_msgs/LaserScan`` without building a message object.

    Parameters
    ----------
    raw : bytes
        CDR (ROS 2, little- or big-endian) or ROS 1 serialisation.
    cdr : bool
        True for ROS 2 CDR, False for ROS 1.

    Returns
    -------
    tuple or None
        ``(sec, nanosec, frame_id, fields (7,) float32, ranges (B,) float32,
        intensities (I,) float32)`` with ``fields`` = angle_min, angle_max,
        angle_increment, time_increment, scan_time, range_min, range_max; None
        when the bytes do not have exactly this layout (the caller then uses
        the generic deserialiser).
    """
    try:
        if cdr:
            if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
                return None
            end = "<" if raw[1] == 1 else ">"
            base = 4
        else:
            end, base = "<", 0
        # ROS 1: uint32 seq, then the stamp; CDR: 4-byte encapsulation, then the stamp
        sec, nsec, flen = struct.unpack_from(end + "iII", raw, 4)
        pos = 16 + flen
        if pos > len(raw):
            return None
        frame = bytes(raw[16:pos]).rstrip(b"\0").decode("utf-8", "replace")
        if cdr:
            pos += (-(pos - base)) % 4
        f32 = np.dtype(end + "f4")
        fields = np.frombuffer(raw, f32, 7, pos)
        pos += 28
        (n,) = struct.unpack_from(end + "I", raw, pos)
        ranges = np.frombuffer(raw, f32, n, pos + 4)
        pos += 4 + 4 * n
        (m,) = struct.unpack_from(end + "I", raw, pos)
        intens = np.frombuffer(raw, f32, m, pos + 4)
        pos += 4 + 4 * m
    except (struct.error, ValueError, IndexError):
        return None
    if not 0 <= len(raw) - pos <= 3:
        return None
    return sec, nsec, frame, fields.astype(np.float32), ranges.astype(np.float32), intens.astype(np.float32)


def decode_image(msg) -> np.ndarray:
    """``sensor_msgs/Image`` or ``CompressedImage`` → ``(H, W, 3)`` uint8 BGR, or ``(H, W)`` for mono.

    Raw 16-bit and float images keep their dtype (``(H, W)`` uint16/float32).
    """
    if hasattr(msg, "format"):  # CompressedImage
        import cv2  # OpenCV: slow to import, only for compressed images

        buf = np.asarray(msg.data, dtype=np.uint8)
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"cannot decode a {msg.format!r} compressed image of {buf.size} bytes")
        if img.ndim == 3 and img.shape[2] == 4:
            img = img[:, :, :3]
        return img
    enc = msg.encoding.lower()
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    channels = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono8": 1, "8uc1": 1, "8uc3": 3}
    if enc in channels:
        c = channels[enc]
        img = (
            data[: h * step].reshape(h, step)[:, : w * c].reshape(h, w, c)
            if c > 1
            else data[: h * step].reshape(h, step)[:, :w]
        )
        if enc in ("rgb8", "rgba8"):
            img = img[:, :, 2::-1]
        elif c == 4:
            img = img[:, :, :3]
        return np.ascontiguousarray(img)
    wide = {"mono16": "u2", "16uc1": "u2", "32fc1": "f4"}
    if enc in wide:
        dt = np.dtype(wide[enc]).newbyteorder(">" if msg.is_bigendian else "<")
        rows = data[: h * step].reshape(h, step)[:, : w * dt.itemsize]
        return np.ascontiguousarray(rows).view(dt).reshape(h, w).astype(dt.newbyteorder("="))
    raise ValueError(f"image encoding {msg.encoding!r} is not supported")
