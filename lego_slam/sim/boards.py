"""Calibration-board images from the simulated D435 colour camera (``data/calibration/``).

A chessboard (9×6 inner corners, 25 mm squares, like OpenCV's sample) and a
ChArUco board (5×7 squares of 40 mm with 20 mm ``DICT_6X6_250`` markers,
``cv2.aruco.CharucoBoard``) are "held by hand" in front of the camera at
0.3–0.8 m, tilted up to about 40°, at places that together cover the whole
image including its corners.  They are rendered through the camera's exact
lens distortion with 3× supersampling (so corners are sub-pixel true), then
get the camera's blur, exposure and sensor noise.

Entry point for the recorder and the CLI: :func:`write_calibration_set`
(``lego-slam simulate --scenario calibration`` calls it); also runnable as
``python -m lego_slam.sim.boards --out DIR --seed N``.

Board frame (both boards, like OpenCV's object points): x along the columns,
y along the rows (down the printed board), z into the board; metres.  Origin:
the first inner corner for the chessboard, the outer top-left corner of the
squares for the ChArUco board.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from lego_slam.core.atomic import atomic_path
from lego_slam.core.errors import CalibrationError
from lego_slam.core.geometry import make_transform, rpy_to_matrix
from lego_slam.sim import raster
from lego_slam.sim.calibration_truth import calibration_truth_dict, check_calibration_set, readme_text
from lego_slam.sim.camera import Blur, CameraParams, finish, optics

MARGIN = 1.0  # white margin around the printed pattern, squares


@dataclass(frozen=True)
class Chessboard:
    """``cols × rows`` inner corners, ``square`` metres (OpenCV ``patternSize``)."""

    cols: int = 9
    rows: int = 6
    square: float = 0.025
    distances: tuple[float, float] = (0.3, 0.6)  # metres from the camera to the board centre
    min_square_px: float = 24.0
    min_inside: float = 1.0  # the whole board must be seen
    quarter_turns: int = 0

    @property
    def grid(self) -> tuple[int, int]:
        """Inner corners per row and per column."""
        return self.cols, self.rows

    @property
    def spec(self) -> str:
        """Board string of ``lego-slam calibrate --board``."""
        return f"chessboard:{self.cols}x{self.rows}:{self.square:g}"

    def object_points(self) -> np.ndarray:
        """``(rows*cols, 3)`` inner corners in the board frame, row by row (x fastest), metres."""
        g = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2) * self.square
        return np.column_stack([g, np.zeros(len(g))])

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Board-frame top-left corner ``(2,)`` and size ``(2,)`` of the printed sheet, metres."""
        tl = -np.array([self.square * (1 + MARGIN)] * 2)
        size = self.square * (np.array([self.cols + 1, self.rows + 1]) + 2 * MARGIN)
        return tl, size

    def texture(self) -> raster.Texture:
        levels = []
        nx, ny = self.cols + 1, self.rows + 1
        for c in (4, 8, 16, 32, 64, 128):
            pattern = (np.add.outer(np.arange(ny), np.arange(nx)) % 2).astype(
                np.uint8
            ) * 255  # top-left black
            img = cv2.resize(pattern, (nx * c, ny * c), interpolation=cv2.INTER_NEAREST)
            m = int(MARGIN * c)
            levels.append(cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255))
        return raster.texture_from_levels(levels)


@dataclass(frozen=True)
class Charuco:
    """ChArUco board of ``squares_x × squares_y`` squares (current, non-legacy OpenCV layout)."""

    squares_x: int = 5
    squares_y: int = 7
    square: float = 0.04
    marker: float = 0.02
    dictionary: str = "DICT_6X6_250"
    distances: tuple[float, float] = (0.3, 0.65)
    min_square_px: float = 36.0  # markers of 18 px: a little over 2 px per bit
    min_inside: float = 0.6  # ChArUco corners are identified individually: partial views are fine
    quarter_turns: int = 1  # held upright or sideways

    @property
    def grid(self) -> tuple[int, int]:
        """Inner corners per row and per column."""
        return self.squares_x - 1, self.squares_y - 1

    @property
    def spec(self) -> str:
        """Board string of ``lego-slam calibrate --board``."""
        return f"charuco:{self.squares_x}x{self.squares_y}:{self.square:g}:{self.marker:g}:{self.dictionary}"

    def board(self) -> cv2.aruco.CharucoBoard:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square, self.marker, d)

    def object_points(self) -> np.ndarray:
        """``(N, 3)`` ChArUco corners (inner chessboard corners) in the board frame, by corner id."""
        return np.asarray(self.board().getChessboardCorners(), dtype=float)

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        tl = -np.array([self.square * MARGIN] * 2)
        size = self.square * (np.array([self.squares_x, self.squares_y]) + 2 * MARGIN)
        return tl, size

    def texture(self) -> raster.Texture:
        b = self.board()
        levels = []
        for c in (16, 32, 64, 128):  # multiples of the 8 cells of a 6x6 marker at half a square
            img = b.generateImage((self.squares_x * c, self.squares_y * c), marginSize=0, borderBits=1)
            m = int(MARGIN * c)
            levels.append(cv2.copyMakeBorder(img, m, m, m, m, cv2.BORDER_CONSTANT, value=255))
        return raster.texture_from_levels(levels)


def board_quad(board, T_cam_board: np.ndarray, shade: float) -> raster.Quad:
    """The printed sheet of ``board`` at pose ``T_cam_board`` (optical frame) as a textured quad."""
    (x0, y0), (w, h) = board.extent()
    R, t = T_cam_board[:3, :3], T_cam_board[:3, 3]
    tl = t + R @ (x0, y0, 0.0)
    tr = t + R @ (x0 + w, y0, 0.0)
    bl = t + R @ (x0, y0 + h, 0.0)
    return raster.Quad(_texture(board), tl, tr, bl, shade=shade, occlude=False)


@functools.lru_cache(maxsize=8)
def _texture(board) -> raster.Texture:
    return board.texture()


def sample_pose(board, params: CameraParams, rng: np.random.Generator, target_uv, *,
                tilt_deg: tuple[float, float] = (5.0, 40.0)) -> np.ndarray:  # fmt: skip
    """A hand-held pose: board centre near pixel ``target_uv``, at ``board.distances``, tilted by ``tilt_deg``.

    Retries until the pose suits calibration as a careful person would hold
    the board: every square edge spans at least ``board.min_square_px`` (the
    11×11 ``cornerSubPix`` window of OpenCV's calibration sample then sees one
    corner; ChArUco markers stay decodable) and the printed pattern is inside
    the image - wholly for the chessboard, at least ``board.min_inside`` of the
    corners for the ChArUco board (which is made to be seen partially).

    Returns
    -------
    (4, 4) float
        ``T_camera_board`` (board in the optical frame).
    """
    gx, gy = board.grid
    grid_pts = board.object_points()
    (x0, y0), (w, h) = board.extent()
    m = board.square * MARGIN * 0.6
    sheet = np.array(
        [[x0 + m, y0 + m, 0], [x0 + w - m, y0 + m, 0], [x0 + w - m, y0 + h - m, 0], [x0 + m, y0 + h - m, 0]]
    )
    centre = np.array([x0 + w / 2, y0 + h / 2, 0.0])
    W, H = params.width, params.height

    def inside(uv, border):
        return (
            (uv[:, 0] > border)
            & (uv[:, 1] > border)
            & (uv[:, 0] < W - 1 - border)
            & (uv[:, 1] < H - 1 - border)
        )

    for attempt in range(3000):
        spread = 1.0 if attempt < 1500 else 0.6  # relax towards the image centre if a spot is hard
        u = params.cx + spread * (target_uv[0] - params.cx) + rng.normal(0, 15)
        v = params.cy + spread * (target_uv[1] - params.cy) + rng.normal(0, 15)
        dist = rng.uniform(*board.distances)
        tilt = math.radians(rng.uniform(*tilt_deg))
        axis = rng.uniform(0, 2 * math.pi)
        roll = math.radians(rng.uniform(-20.0, 20.0) + board.quarter_turns * 90.0 * rng.integers(0, 2))
        R = rpy_to_matrix(tilt * math.cos(axis), tilt * math.sin(axis), roll)
        ray = np.array([(u - params.cx) / params.fx, (v - params.cy) / params.fy, 1.0])
        t = ray / np.linalg.norm(ray) * dist - R @ centre
        P = grid_pts @ R.T + t
        if P[:, 2].min() < 0.15 or float(R[:, 2] @ t) <= 0:
            continue
        g, _ = cv2.projectPoints(P, np.zeros(3), np.zeros(3), params.K, params.D)
        g = g.reshape(gy, gx, 2)
        step = min(
            np.linalg.norm(np.diff(g, axis=0), axis=-1).min(),
            np.linalg.norm(np.diff(g, axis=1), axis=-1).min(),
        )
        if step < board.min_square_px:
            continue
        if board.min_inside < 1.0:
            ok = inside(g.reshape(-1, 2), 6).mean() >= board.min_inside
        else:
            uv, _ = cv2.projectPoints(sheet @ R.T + t, np.zeros(3), np.zeros(3), params.K, params.D)
            ok = bool(inside(uv.reshape(-1, 2), 3).all())
        if ok:
            return make_transform(R, t)
    raise CalibrationError(f"{board.spec}: no hand-held pose near pixel {tuple(target_uv)} fits the image")


def _background(opt: raster.Optics, rng: np.random.Generator) -> raster.Canvas:
    """Out-of-focus office clutter behind the board: soft rectangles on a gradient."""
    w, h = opt.size
    lw, lh = 64, 48
    img = np.empty((lh, lw, 3), np.float32)
    g = np.linspace(0.0, 1.0, lh, dtype=np.float32)[:, None, None]
    img[:] = rng.uniform(0.25, 0.6, 3).astype(np.float32) * (0.7 + 0.3 * g)
    for _ in range(int(rng.integers(6, 14))):
        x, y = int(rng.integers(0, lw)), int(rng.integers(0, lh))
        img[y : y + int(rng.integers(4, 24)), x : x + int(rng.integers(4, 30))] = rng.uniform(0.05, 0.8, 3)
    img = cv2.GaussianBlur(img, (0, 0), 1.2)
    colour = cv2.resize(img, (w // (2 * opt.s), h // (2 * opt.s)), interpolation=cv2.INTER_CUBIC)
    luma = cv2.resize(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), (w, h), interpolation=cv2.INTER_CUBIC)
    return raster.Canvas(luma, colour)


def render_board(board, T_cam_board: np.ndarray, params: CameraParams, rng: np.random.Generator, *,
                 exposure: float = 1.0, blur: Blur | float | None = None) -> np.ndarray:  # fmt: skip
    """``(H, W, 3)`` uint8 BGR image of ``board`` at ``T_cam_board`` (optical frame) in front of clutter."""
    opt = optics(params)
    canvas = _background(opt, rng)
    n = T_cam_board[:3, 2]
    light = np.array([0.3, -0.8, -0.5]) / np.linalg.norm([0.3, -0.8, -0.5])
    shade = 0.8 + 0.25 * abs(float(n @ light))
    raster.draw_quads(canvas, [board_quad(board, T_cam_board, shade)], opt, None)
    return finish(canvas, params, rng, exposure=exposure, blur=blur)


def _targets(n: int) -> list[tuple[float, float]]:
    """Board-centre targets visiting the image centre, edges and corners in turn."""
    grid = [
        (0.5, 0.5),
        (0.2, 0.2),
        (0.8, 0.8),
        (0.8, 0.2),
        (0.2, 0.8),
        (0.5, 0.2),
        (0.5, 0.8),
        (0.2, 0.5),
        (0.8, 0.5),
    ]
    return [grid[k % len(grid)] for k in range(n)]


def write_calibration_set(out_dir: str | os.PathLike[str], params: CameraParams | None = None,
                          rng: np.random.Generator | int = 0, n_chessboard: int = 15, n_charuco: int = 12,
                          *, jpeg_quality: int = 92) -> Path:  # fmt: skip
    """Write ``chessboard/*.jpg``, ``charuco/*.jpg``, ``truth.yaml`` and ``README.md`` into ``out_dir`` (atomically).

    Parameters
    ----------
    out_dir : path
        Output folder (replaced as a whole).
    params : CameraParams or None
        The simulated camera (default: the D435 defaults); rendered with 3× supersampling.
    rng : numpy.random.Generator or int
        Randomness of poses, lighting, blur and noise (an int is a seed).
    n_chessboard, n_charuco : int
        Number of views of each board.

    Returns
    -------
    Path
        ``out_dir``.  ``truth.yaml`` is a ROS ``camera_calibration`` file of the
        true intrinsics (loadable with ``lego_slam.camera.CameraModel.load``)
        plus the board specs and every view's true ``T_camera_board``.
    """
    params = CameraParams() if params is None else params
    seed = rng if isinstance(rng, int) else None
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    ss = dataclasses.replace(params, supersample=3)
    boards = {"chessboard": (Chessboard(), n_chessboard), "charuco": (Charuco(), n_charuco)}
    views = []
    with atomic_path(out_dir, directory=True) as tmp:
        for name, (board, n) in boards.items():
            (tmp / name).mkdir(parents=True)
            for k, (fu, fv) in enumerate(_targets(n)):
                tilts = (5.0, 22.0) if k % 2 == 0 else (22.0, 40.0)  # every other view strongly tilted
                T = sample_pose(board, params, rng, (fu * params.width, fv * params.height), tilt_deg=tilts)
                blur = Blur(
                    float(rng.uniform(0.35, 0.8)), float(rng.uniform(0.0, 1.2)), float(rng.uniform(0, np.pi))
                )
                img = render_board(board, T, ss, rng, exposure=float(rng.uniform(0.75, 1.15)), blur=blur)
                fname = f"{name}/{name}_{k:02d}.jpg"
                cv2.imwrite(str(tmp / fname), img, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
                tilt = math.degrees(math.acos(min(1.0, abs(float(T[2, 2])))))
                (x0, y0), (w, h) = board.extent()
                dist = float(np.linalg.norm(T[:3, :3] @ (x0 + w / 2, y0 + h / 2, 0.0) + T[:3, 3]))
                views.append({"file": fname, "board": name, "distance": round(dist, 4),
                              "tilt_deg": round(tilt, 2), "T_camera_board": np.round(T, 9).tolist()})  # fmt: skip
        truth = calibration_truth_dict(params, boards, views)
        truth["seed"] = seed
        truth["check"] = check_calibration_set(tmp, boards, params)
        (tmp / "truth.yaml").write_text(yaml.safe_dump(truth, sort_keys=False, default_flow_style=None))
        (tmp / "README.md").write_text(readme_text(truth, boards, jpeg_quality))
    return Path(out_dir)


def main(argv: list[str] | None = None) -> int:
    """``python -m lego_slam.sim.boards --out DIR --seed N``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output folder (replaced)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--chessboard", type=int, default=15, help="number of chessboard views")
    ap.add_argument("--charuco", type=int, default=12, help="number of ChArUco views")
    a = ap.parse_args(argv)
    write_calibration_set(a.out, CameraParams(), a.seed, a.chessboard, a.charuco)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
