"""The mapper's defaults: a narrow robust loss, and markers seen only small left out."""

from __future__ import annotations

import numpy as np

from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.core.geometry import invert_transform
from lego_slam.marker_slam import BundleConfig, MapperConfig, bundle_adjust, true_map
from lego_slam.marker_slam.mapper import too_small
from lego_slam.marker_slam.motion import WHEELS, motion_priors
from lego_slam.marker_slam.synthetic import SyntheticConfig, look_at, synthetic_observations
from lego_slam.sim.world import load_world

CAM = CameraModel(np.array([[611.6, 0, 322.7], [0, 610.9, 237.4], [0, 0, 1]]), np.zeros(5), 640, 480)


class _Sightings:
    """The fields of Observations that too_small reads."""

    def __init__(self, ids, sides):
        self.ids = np.asarray(ids)
        square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        self.corners = np.array([square * s + 100.0 for s in sides])
        self.dictionary = "DICT_4X4_100"

    def __len__(self):
        return len(self.ids)


def _circle(seed: int, noise_px: float):
    """The room's true layout, 60 optical frames on a 0.6 m circle looking outwards, and their sightings."""
    truth = true_map(load_world(data.path("worlds/room.yaml")))
    cams = []
    for t in np.linspace(0.0, 2 * np.pi, 60, endpoint=False):
        pos = np.array([2.5 + 0.6 * np.cos(t), 2.0 + 0.6 * np.sin(t), 0.25])
        cams.append(look_at(pos, pos + np.array([np.cos(t), np.sin(t), 0.0])))
    cams = np.array(cams)
    cfg = SyntheticConfig(noise_px=noise_px)
    return truth, cams, synthetic_observations(truth, cams, CAM, rng=np.random.default_rng(seed), config=cfg)


def test_by_default_a_marker_must_once_be_seen_at_four_pixels_a_cell():
    # 4x4 markers: 6 cells a side, 24 px; id 3 was seen once large enough, with its small sightings
    obs = _Sightings([1, 1, 2, 3, 3], [18.0, 22.0, 23.9, 12.0, 24.5])
    assert too_small(obs, MapperConfig().min_cell_px) == [1, 2]


def test_a_few_biased_sightings_pull_the_default_loss_less():
    truth, cams, obs = _circle(seed=4, noise_px=0.1)
    ids, counts = np.unique(obs.ids, return_counts=True)
    target = int(ids[np.argmax(counts)])
    s = np.flatnonzero(obs.ids == target)[::3]  # a third of its sightings: the marker looks 1 px smaller
    c = obs.corners[s]
    centre = c.mean(axis=1, keepdims=True)
    side = np.linalg.norm(c - np.roll(c, -1, axis=1), axis=2).mean(axis=1)[:, None, None]
    obs.corners[s] = centre + (c - centre) * (1.0 - 1.5 / side)
    obs._norm = None
    root = int(ids[0] if ids[0] != target else ids[1])
    T0 = invert_transform(truth.pose(root))
    markers = {int(i): T0 @ truth.pose(int(i)) for i in ids}
    frames = {int(f): T0 @ cams[f] for f in np.unique(obs.frame)}
    err = {}
    for f_scale in (2.0, BundleConfig().f_scale):
        ba = bundle_adjust(obs, markers, frames, root, BundleConfig(f_scale=f_scale))
        k = int(np.flatnonzero(ba.marker_ids == target)[0])
        err[f_scale] = np.linalg.norm(ba.T_map_m[k, :3, 3] - markers[target][:3, 3])
    assert BundleConfig().f_scale < 2.0
    assert err[BundleConfig().f_scale] < 0.8 * err[2.0], err


def test_the_markers_calibrate_the_scale_of_the_motion_prior():
    truth, cams, obs = _circle(seed=6, noise_px=0.2)
    odom = cams.copy()
    odom[:, :3, 3] *= 1.03  # odometry 3 % long (a wheel radius off)
    ids = np.unique(obs.ids)
    root = int(ids[0])
    T0 = invert_transform(truth.pose(root))
    markers = {int(i): T0 @ truth.pose(int(i)) for i in ids}
    frames = {int(f): T0 @ cams[f] for f in np.unique(obs.frame)}
    rel = motion_priors(odom, np.array(sorted(frames)), WHEELS)
    err, scale = {}, {}
    for sigma in (0.0, BundleConfig().motion_scale_sigma):
        ba = bundle_adjust(
            obs, markers, frames, root, BundleConfig(relative_poses=rel, motion_scale_sigma=sigma)
        )
        t = np.array([markers[int(i)][:3, 3] for i in ba.marker_ids])
        err[sigma] = np.sqrt(np.mean(np.sum((ba.T_map_m[:, :3, 3] - t) ** 2, axis=1)))
        scale[sigma] = ba.info["motion_scale"]
    assert scale[0.0] == 1.0
    assert abs(scale[BundleConfig().motion_scale_sigma] - 1 / 1.03) < 0.01, scale
    assert err[BundleConfig().motion_scale_sigma] < 0.5 * err[0.0], err
