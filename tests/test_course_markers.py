"""The course's marker notebooks (09, 10): the report's Listing 2 on today's OpenCV, Listing 3 with another camera."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from lego_slam.aruco import get_dictionary
from lego_slam.camera import CameraModel
from lego_slam.core import data
from lego_slam.course import nb09, nb10
from lego_slam.marker_slam import baseline_map, map_error, true_map
from lego_slam.marker_slam.synthetic import SyntheticConfig, look_at, synthetic_observations
from lego_slam.sim.world import load_world

CAM = CameraModel(
    np.array([[611.6, 0, 322.7], [0, 610.9, 237.4], [0, 0, 1]]),
    np.array([0.128, -0.262, 0.0011, -0.0007, 0]),
    640,
    480,
)


@pytest.fixture(scope="module")
def spin():
    """Sightings of the room's markers from a camera turning on a small circle, and the layout."""
    truth = true_map(load_world(data.path("worlds/room.yaml")))
    cams = []
    for t in np.linspace(0, 2 * np.pi * 1.05, 80):
        pos = np.array([2.5 + 0.1 * np.cos(t), 2.0 + 0.1 * np.sin(t), 0.25])
        cams.append(look_at(pos, pos + np.array([np.cos(t), np.sin(t), 0.0])))
    obs = synthetic_observations(
        truth, np.array(cams), CAM, rng=np.random.default_rng(5), config=SyntheticConfig(noise_px=0.3)
    )
    return obs, truth


def test_listing3_with_the_reports_camera_is_baseline_map(spin):
    obs, _ = spin
    mine = nb10.listing3_with_camera(obs, nb10.report_camera)
    base = baseline_map(obs).map
    assert mine.ids.tolist() == base.ids.tolist()
    np.testing.assert_allclose(mine.T, base.T, atol=1e-12)


def test_a_camera_from_every_known_marker_beats_one_marker(spin):
    obs, truth = spin
    one = map_error(nb10.listing3_with_camera(obs, nb10.report_camera), truth).position_rmse
    every = map_error(nb10.listing3_with_camera(obs, nb10.solution_locate_camera), truth).position_rmse
    assert every < one


def test_placement_errors_start_at_zero(spin):
    obs, truth = spin
    err = nb10.placement_errors(baseline_map(obs), truth)
    assert err[0] == pytest.approx(0.0, abs=1e-9) and err.shape == (len(baseline_map(obs).order),)


@pytest.mark.skipif(hasattr(cv2.aruco, "estimatePoseSingleMarkers"), reason="this OpenCV has the old API")
def test_the_reports_listing2_fails_on_opencv_4_7_and_later():
    frame = np.full((120, 120, 3), 255, np.uint8)
    with pytest.raises(AttributeError):
        nb09.report_listing2(frame, CAM.K, CAM.D, 0.12, get_dictionary("DICT_4X4_100"))


def test_the_tilt_floor_grows_fourfold_from_1_to_2_m():
    assert nb09.tilt_growth() == pytest.approx(4.0)
