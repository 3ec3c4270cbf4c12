"""Simulated RealSense D435 colour camera: parameters and a fast marker renderer.

The renderer is a small rasteriser made for one job: producing frames in which
``cv2.aruco`` finds the world's markers about as well (and as badly) as on the
real robot.  A frame is built in five steps:

1. **Room** (:mod:`lego_slam.sim.wallscene`) - walls and obstacles as vertical
   surfaces from the floor to their height, a parquet floor and a ceiling,
   ray-cast every 3 px through a per-azimuth table of the nearest edges.
2. **Markers** - every marker (with a one-cell white quiet zone) is a textured
   quad mapped with one ``cv2.warpPerspective`` into its bounding box of an
   ideal *pinhole* canvas (:mod:`lego_slam.sim.raster`); texture mip-levels
   avoid aliasing; a per-pixel depth test against the wall table hides markers
   behind obstacles or partitions; markers behind the camera, facing away or
   out of view are culled.
3. **Lens distortion** - one ``cv2.remap`` from the pinhole canvas (slightly
   wider than the image) to the distorted image, through the exact inverse of
   the plumb_bob model, so a rendered point lands where ``cv2.projectPoints``
   puts it (to < 0.01 px).
4. **Optics and sensor** - defocus and motion blur, exposure, vignetting, photon
   and read noise and gamma on the luminance at full resolution; colour at half
   resolution with blotchy chroma noise (as demosaicing and JPEG 4:2:0 leave it).
5. **Compression** - :func:`encode_jpeg`, called by the recorder.

Time per frame: ``docs/benchmarks/sim_camera.md`` (from ``tests/benchmarks/bench_sim_camera.py``).
The renderer needs only ``world.markers`` and ``world.segments()`` (and, if the
world has it, ``world.segment_heights()``).

Frames: ``camera_link`` is x forward, y left, z up (REP 103);
``camera_color_optical_frame`` is x right, y down, z forward.  Poses handed to
:func:`render_frame` are ``T_map_optical`` (optical frame in ``map``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, fields

import cv2
import numpy as np

from lego_slam.core.errors import WorldError
from lego_slam.core.geometry import invert_transform, make_transform, rpy_to_matrix
from lego_slam.io.types import CameraInfo
from lego_slam.sim import raster, wallscene

#: Rotation ``R_camera_link_optical``: columns are the optical axes in ``camera_link``.
R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Blur:
    """Optical blur of one frame, in output pixels.

    Attributes
    ----------
    defocus_sigma : float
        Standard deviation of a Gaussian point-spread function, px.
    motion_length : float
        Length of a linear motion streak, px (0: none).
    motion_angle : float
        Direction of the streak in the image, radians from +u (right) towards +v (down).
    """

    defocus_sigma: float = 0.0
    motion_length: float = 0.0
    motion_angle: float = 0.0


@dataclass(frozen=True)
class CameraParams:
    """RealSense D435 colour stream as simulated (defaults: 640×480 at 6 Hz).

    Attributes
    ----------
    width, height : int
        Image size, px.
    fx, fy, cx, cy : float
        Pinhole intrinsics, px (pixel centres at integer coordinates, OpenCV convention).
    distortion : tuple of 5 float
        plumb_bob ``(k1, k2, p1, p2, k3)`` as ``cv2.projectPoints`` uses them.
    fps : float
        Frame rate, Hz (the D435 colour sensor offers 6, 15, 30 and 60).
    mount_xyz : (3,) float
        Position of ``camera_link`` in ``base_link``, metres.
    mount_rpy : (3,) float
        Orientation of ``camera_link`` in ``base_link``: roll, pitch, yaw (rad,
        ROS fixed-axis; negative pitch tilts the camera up).
    exposure_time : float
        Shutter time, s (sets the motion-blur length, see :func:`motion_blur`).
    defocus_sigma : float
        Default Gaussian blur, px, used when a frame is rendered with ``blur=None``.
    read_noise : float
        Standard deviation of the signal-independent noise, linear units (1 = white).
    shot_noise : float
        Photon noise: variance ``shot_noise * signal`` (linear units).
    vignetting : float
        Relative brightness loss in the image corners.
    gamma : float
        Encoding gamma of the output (≈ sRGB).
    jpeg_quality : int
        Quality of the ``CompressedImage`` stream.
    supersample : int
        Anti-aliasing factor: the scene is rendered at ``supersample`` times the
        resolution and box-filtered down (1 for the robot's frames, 3 for
        calibration boards).
    wall_height : float
        Height of walls and obstacles when the world does not give one, metres.
    frame_id, link_frame_id : str
        Optical and link frame names.
    """

    width: int = 640
    height: int = 480
    fx: float = 611.6
    fy: float = 610.9
    cx: float = 322.7
    cy: float = 237.4
    distortion: tuple[float, float, float, float, float] = (0.128, -0.262, 0.0011, -0.0007, 0.0)
    fps: float = 6.0
    mount_xyz: tuple[float, float, float] = (0.07, 0.0, 0.16)
    mount_rpy: tuple[float, float, float] = (0.0, -0.035, 0.0)
    exposure_time: float = 0.012
    defocus_sigma: float = 0.5
    read_noise: float = 0.002
    shot_noise: float = 0.0006
    vignetting: float = 0.25
    gamma: float = 2.2
    jpeg_quality: int = 85
    supersample: int = 1
    wall_height: float = 2.5
    frame_id: str = "camera_color_optical_frame"
    link_frame_id: str = "camera_link"

    def __post_init__(self) -> None:
        if len(self.distortion) != 5:
            raise WorldError(f"camera: distortion needs 5 plumb_bob coefficients, got {len(self.distortion)}")
        if self.width <= 0 or self.height <= 0 or self.fx <= 0 or self.fy <= 0:
            raise WorldError(f"camera: invalid size {self.width}x{self.height} or focal {self.fx}, {self.fy}")
        if int(self.supersample) < 1:
            raise WorldError(f"camera: supersample must be >= 1, got {self.supersample}")

    @property
    def K(self) -> np.ndarray:
        """``(3, 3)`` intrinsic matrix, px."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def D(self) -> np.ndarray:
        """``(5,)`` plumb_bob distortion coefficients."""
        return np.asarray(self.distortion, dtype=float)

    def T_base_link(self) -> np.ndarray:
        """``(4, 4)`` pose of ``camera_link`` in ``base_link``."""
        return make_transform(rpy_to_matrix(*self.mount_rpy), self.mount_xyz)

    @staticmethod
    def T_link_optical() -> np.ndarray:
        """``(4, 4)`` pose of the optical frame in ``camera_link`` (pure rotation)."""
        return make_transform(R_LINK_OPTICAL)

    def T_base_optical(self) -> np.ndarray:
        """``(4, 4)`` pose of ``camera_color_optical_frame`` in ``base_link``."""
        return self.T_base_link() @ self.T_link_optical()

    def to_camera_info(self, stamp: float = 0.0) -> CameraInfo:
        """The ``sensor_msgs/CameraInfo`` the RealSense driver would publish (unrectified).

        Examples
        --------
        >>> info = CameraParams().to_camera_info()
        >>> info.width, info.height, float(info.K[0, 0]), info.distortion_model
        (640, 480, 611.6, 'plumb_bob')
        """
        P = np.zeros((3, 4))
        P[:3, :3] = self.K
        return CameraInfo(
            width=int(self.width),
            height=int(self.height),
            K=self.K,
            D=self.D,
            distortion_model="plumb_bob",
            R=np.eye(3),
            P=P,
            frame_id=self.frame_id,
            stamp=float(stamp),
        )

    def to_dict(self) -> dict:
        """Plain YAML-able dict (tuples become lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "camera") -> CameraParams:
        """Build from a dict as written by :meth:`to_dict`; missing keys keep their defaults.

        Raises
        ------
        WorldError
            On an unknown key or a value of the wrong shape (the message names ``source``).
        """
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise WorldError(f"{source}: unknown camera keys {unknown}; known: {sorted(known)}")
        kwargs = {}
        for key, value in data.items():
            default = getattr(cls, key)
            try:
                if isinstance(default, tuple):
                    value = tuple(float(v) for v in value)
                    if len(value) != len(default):
                        raise ValueError(f"expected {len(default)} numbers")
                elif isinstance(default, bool | str):
                    value = type(default)(value)
                elif isinstance(default, int):
                    value = int(value)
                else:
                    value = float(value)
            except (TypeError, ValueError) as exc:
                raise WorldError(f"{source}: camera key {key!r}: {value!r} is invalid ({exc})") from None
            kwargs[key] = value
        return cls(**kwargs)


def motion_blur(
    params: CameraParams,
    angular_velocity: np.ndarray,
    linear_velocity: np.ndarray | None = None,
    depth: float = 1.5,
) -> Blur:
    """Blur of a frame taken while the camera moves, at the image centre.

    Parameters
    ----------
    angular_velocity : (3,) float
        Camera angular velocity in the optical frame, rad/s (a robot turning
        left at ``w`` rad/s has ``[0, -w, 0]``).
    linear_velocity : (3,) float or None
        Camera velocity in the optical frame, m/s.
    depth : float
        Typical scene depth for the translational part, metres.

    Returns
    -------
    Blur
        ``params.defocus_sigma`` plus a streak of length ``|image velocity| * exposure_time``.
    """
    w = np.asarray(angular_velocity, dtype=float)
    v = np.zeros(3) if linear_velocity is None else np.asarray(linear_velocity, dtype=float)
    du = -params.fx * w[1] - params.fx * v[0] / depth
    dv = params.fy * w[0] - params.fy * v[1] / depth
    length = math.hypot(du, dv) * params.exposure_time
    return Blur(params.defocus_sigma, float(length), float(math.atan2(dv, du)))


@functools.lru_cache(maxsize=8)
def optics(params: CameraParams) -> raster.Optics:
    """Distortion maps and pinhole canvas for ``params`` (cached)."""
    return raster.build_optics(params)


def render_frame(
    world,
    T_map_optical: np.ndarray,
    params: CameraParams,
    rng: np.random.Generator,
    *,
    exposure: float = 1.0,
    blur: Blur | float | None = None,
) -> np.ndarray:
    """Render one colour frame of ``world`` seen from ``T_map_optical``.

    Parameters
    ----------
    world : World-like
        Anything with ``.segments()`` → ``(M, 4)`` wall/obstacle edges (metres,
        ``map``) and ``.markers`` (objects with ``id``, ``dictionary``, ``size``
        (black square side, metres) and ``T_map_marker`` (4, 4); marker frame:
        z out of the wall, x right, y up).  Optional: ``segment_heights()`` →
        ``(M,)`` height of each edge (metres; else every edge is
        ``params.wall_height`` tall, or ``world.wall_height`` if it has one).
    T_map_optical : (4, 4) float
        Pose of ``camera_color_optical_frame`` in ``map``.
    params : CameraParams
    rng : numpy.random.Generator
        Source of the sensor noise (same state → identical frame).
    exposure : float
        Relative exposure (1 = well exposed; < 1 darker and noisier, > 1 clipped whites).
    blur : Blur, float or None
        Optical blur; a float is a defocus sigma in px; None uses ``params.defocus_sigma``.

    Returns
    -------
    (height, width, 3) uint8
        BGR image, distorted like the real lens.
    """
    opt = optics(params)
    T_map_optical = np.asarray(T_map_optical, dtype=float)
    segments, heights = scene_edges(world, params)
    scene = wallscene.WallScene(segments, heights, T_map_optical, opt)
    canvas = scene.background()
    T_optical_map = invert_transform(T_map_optical)
    quads = wallscene.marker_quads(list(world.markers), T_optical_map, opt, scene.height)
    raster.draw_quads(canvas, quads, opt, scene)
    return finish(canvas, params, rng, exposure=exposure, blur=blur)


def scene_edges(world, params: CameraParams) -> tuple[np.ndarray, np.ndarray]:
    """``(M, 4)`` edges and ``(M,)`` heights (metres) of a World-like object, validated."""
    segments = np.asarray(world.segments(), dtype=float).reshape(-1, 4)
    if hasattr(world, "segment_heights"):
        heights = np.asarray(world.segment_heights(), dtype=float).reshape(-1)
        if heights.shape != (len(segments),):
            raise WorldError(f"segment_heights() gives {heights.shape[0]} heights for {len(segments)} edges")
    else:
        heights = np.full(len(segments), float(getattr(world, "wall_height", params.wall_height)))
    return segments, heights


def finish(
    canvas: raster.Canvas,
    params: CameraParams,
    rng: np.random.Generator,
    *,
    exposure: float = 1.0,
    blur: Blur | float | None = None,
) -> np.ndarray:
    """Pinhole canvas (linear radiance) → distorted, blurred, noisy ``(H, W, 3)`` uint8 BGR frame.

    Luminance is processed at full resolution; colour (Cr, Cb) at half resolution, as a
    Bayer sensor's demosaicing and the JPEG 4:2:0 stream would leave it anyway.
    """
    opt = optics(params)
    H, W = params.height, params.width
    lum = cv2.remap(canvas.luma, opt.map_x, opt.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if opt.s > 1:
        lum = cv2.resize(lum, (W, H), interpolation=cv2.INTER_AREA)
    if blur is None:
        blur = Blur(params.defocus_sigma)
    elif not isinstance(blur, Blur):
        blur = Blur(float(blur))
    lum = raster.apply_blur(lum, blur)
    lum = cv2.max(cv2.multiply(lum, opt.vignette, scale=float(exposure)), 0.0)
    # photon + read noise
    sigma = cv2.sqrt(cv2.addWeighted(lum, float(params.shot_noise), lum, 0.0, float(params.read_noise**2)))
    lum = cv2.max(cv2.add(lum, cv2.multiply(rng.standard_normal((H, W), dtype=np.float32), sigma)), 0.0)
    # gamma: square-root encoding (saturating at white), then an 8-bit table to the camera's gamma
    y8 = cv2.LUT(cv2.convertScaleAbs(cv2.sqrt(lum), alpha=255.0), opt.gamma_lut)
    # colour planes at half resolution, with blotchy chroma noise (demosaicing)
    hc, wc = canvas.colour.shape[:2]
    w, h = opt.size
    m = opt.map_lo
    cmap = np.dstack([(m[..., 0] + 0.5) * (wc / w) - 0.5, (m[..., 1] + 0.5) * (hc / h) - 0.5]).astype(
        np.float32
    )
    col = cv2.remap(canvas.colour_planes(), cmap, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    col = cv2.convertScaleAbs(cv2.sqrt(cv2.max(col * np.float32(exposure), 0.0)), alpha=255.0)
    crcb = cv2.cvtColor(cv2.LUT(col, opt.gamma_lut), cv2.COLOR_BGR2YCrCb)[..., 1:].astype(np.float32)
    chroma_sigma = 0.5 * 255.0 * float(np.sqrt(params.read_noise**2 + params.shot_noise * 0.25))
    noise = rng.standard_normal(((hc + 1) // 2, (wc + 1) // 2, 2), dtype=np.float32)
    crcb += cv2.resize(noise, (crcb.shape[1], crcb.shape[0]), interpolation=cv2.INTER_LINEAR) * np.float32(
        chroma_sigma
    )
    crcb = cv2.resize(crcb, (W, H), interpolation=cv2.INTER_LINEAR)
    ycc = cv2.merge([y8, *cv2.split(cv2.convertScaleAbs(crcb))])
    return cv2.cvtColor(ycc, cv2.COLOR_YCrCb2BGR)


def encode_jpeg(img: np.ndarray, quality: int = 85) -> bytes:
    """JPEG bytes of a BGR (or grayscale) ``uint8`` image, as in ``CompressedImage.data``."""
    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(img), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"JPEG encoding failed for an image of shape {np.shape(img)}")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """Inverse of :func:`encode_jpeg`: ``(H, W, 3)`` uint8 BGR."""
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
