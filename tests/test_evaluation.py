"""Evaluation metrics: known answers, bad input, and agreement with evo."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lego_slam.core import geometry as geo
from lego_slam.core.errors import TrajectoryError
from lego_slam.evaluation import (
    AssociationConfig,
    Trajectory,
    associate,
    ate,
    compare,
    drift,
    fit_alignment,
    nearest_indices,
    pair_indices,
    read_relations,
    read_tum,
    relations_error,
    rotation_angle_deg,
    rpe,
    umeyama,
    write_tum,
)


def _wiggly(n=300, seed=0, dt=0.1, t0=10.0):
    """A smooth 3D trajectory with varied orientation (not planar, not degenerate)."""
    rng = np.random.default_rng(seed)
    t = t0 + dt * np.arange(n)
    s = np.linspace(0, 4 * np.pi, n)
    pos = np.column_stack([3 * np.cos(s) + 0.1 * s, 2 * np.sin(1.3 * s), 0.3 * np.sin(0.7 * s)])
    rpy = np.column_stack([0.1 * np.sin(s), 0.05 * np.cos(2 * s), s + 0.2 * rng.standard_normal(n)])
    R = geo.rpy_to_matrix(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = pos
    return Trajectory.from_matrices(t, T, name="ref")


def _perturb(ref: Trajectory, seed=1, sigma=0.05, T_off=None, stamp_jitter=0.0, scale=1.0):
    rng = np.random.default_rng(seed)
    T = ref.matrices.copy()
    T[:, :3, 3] = scale * T[:, :3, 3] + sigma * rng.standard_normal((len(ref), 3))
    small = geo.rpy_to_matrix(*(0.02 * rng.standard_normal((3, len(ref)))))
    T[:, :3, :3] = T[:, :3, :3] @ small
    if T_off is not None:
        T = T_off @ T
    stamps = ref.stamps + stamp_jitter * rng.uniform(-1, 1, len(ref))
    return Trajectory.from_matrices(stamps, T, name="est")


T_OFF = geo.make_transform(geo.rpy_to_matrix(0.1, -0.2, 1.0), [1.0, -2.0, 0.5])


# ---------------------------------------------------------------- alignment and association
def test_umeyama_recovers_similarity_exactly():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((50, 3))
    R = geo.rpy_to_matrix(0.3, -0.4, 2.0)
    y = 1.7 * x @ R.T + [1.0, 2.0, 3.0]
    Rf, t, s = umeyama(x, y, with_scale=True)
    np.testing.assert_allclose(Rf, R, atol=1e-12)
    np.testing.assert_allclose(t, [1, 2, 3], atol=1e-12)
    assert s == pytest.approx(1.7, abs=1e-12)


def test_umeyama_degenerate_raises():
    with pytest.raises(TrajectoryError, match="degenerate"):
        umeyama(np.zeros((5, 3)), np.zeros((5, 3)))


def test_ate_is_zero_after_se3_alignment_of_rigidly_moved_copy():
    ref = _wiggly()
    est = Trajectory.from_matrices(ref.stamps, T_OFF @ ref.matrices, name="moved")
    r = ate(est, ref, align="se3")
    assert r.translation.rmse < 1e-9 and r.rotation.max < 1e-6
    # without alignment the error is the offset's effect, clearly non-zero
    assert ate(est, ref, align="none").translation.rmse > 1.0
    # se2 cannot undo a roll/pitch: some error remains
    assert ate(est, ref, align="se2").translation.rmse > 0.01


def test_se2_and_first_alignment_planar():
    rng = np.random.default_rng(0)
    t = np.arange(100.0)
    poses = np.column_stack([np.cumsum(rng.uniform(0, 0.1, 100)), np.sin(t / 10), t / 30])
    ref = Trajectory.from_se2(t, poses, name="ref")
    off = np.array([2.0, -1.0, 0.7])
    est = Trajectory.from_se2(t, geo.compose(off, poses), name="est")
    assert ate(est, ref, align="se2").translation.rmse < 1e-9
    assert ate(est, ref, align="first").translation.rmse < 1e-9
    al = fit_alignment(est, ref, "se2")
    assert al.to_dict()["yaw_deg"] == pytest.approx(-np.degrees(0.7), abs=1e-9)


def test_sim3_recovers_scale():
    ref = _wiggly()
    est = _perturb(ref, sigma=0.0, T_off=T_OFF, scale=0.5)
    # perturb's scale is applied before the offset; undo: sim3 must find 2.0
    r = ate(est, ref, align="sim3")
    assert r.alignment.scale == pytest.approx(2.0, rel=1e-3)
    assert r.translation.rmse < ate(est, ref, align="se3").translation.rmse / 10


def test_nearest_association_respects_max_dt():
    ia, ib = nearest_indices(np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.005, 1.5, 2.011, 3.0]), 0.01)
    assert ia.tolist() == [0, 3] and ib.tolist() == [0, 3]


def test_interpolated_association_exact_for_linear_motion():
    t = np.arange(0, 10.0, 1.0)
    ref = Trajectory.from_se2(t, np.column_stack([t, 2 * t, np.zeros_like(t)]), name="ref")
    te = np.arange(0.5, 9.0, 0.5)
    est = Trajectory.from_se2(te, np.column_stack([te, 2 * te, np.zeros_like(te)]), name="est")
    a = associate(est, ref, AssociationConfig(method="interpolate"))
    assert len(a) == len(te)
    np.testing.assert_allclose(a.ref.positions, a.est.positions, atol=1e-12)
    # a reference gap wider than max_gap is not bridged
    sparse = ref.subset(np.array([0, 1, 2, 8, 9]))
    a2 = associate(est, sparse, AssociationConfig(method="interpolate", max_gap=1.5))
    assert np.all((a2.est.stamps <= 2) | (a2.est.stamps >= 8))


# ---------------------------------------------------------------- RPE and drift
def test_pair_indices_time_delta():
    t = Trajectory.from_se2(np.arange(0, 10, 0.5), np.zeros((20, 3)))
    p = pair_indices(t, 2.0, "s")
    assert p.tolist() == [[0, 4], [4, 8], [8, 12], [12, 16]]
    pa = pair_indices(t, 2.0, "s", all_pairs=True)
    assert len(pa) == 16 and np.all(np.diff(t.stamps[pa], axis=1) == 2.0)


def test_rpe_known_scale_error():
    # estimate travels 10 % further per metre along a straight line: RPE per 1 m = 0.1 m
    t = np.arange(0, 20.0, 0.125)  # binary-exact steps: every pair spans exactly 1 m
    ref = Trajectory.from_se2(t, np.column_stack([t, 0 * t, 0 * t]), name="ref")
    est = Trajectory.from_se2(t, np.column_stack([1.1 * t, 0 * t, 0 * t]), name="est")
    r = rpe(est, ref, delta=1.0, unit="m", all_pairs=True)
    assert r.translation.mean == pytest.approx(0.1, abs=1e-9)
    assert r.rotation.max == pytest.approx(0.0, abs=1e-9)
    d = drift(est, ref)
    assert d.drift_percent == pytest.approx(100 * 0.1 * t[-1] / t[-1], rel=1e-9)


def test_rpe_delta_too_large_raises():
    ref = _wiggly(50)
    with pytest.raises(TrajectoryError, match="no pose pair"):
        rpe(ref.with_name("est"), ref, delta=1e4, unit="m")


def test_drift_heading():
    t = np.arange(0, 10.0, 0.1)
    ref = Trajectory.from_se2(t, np.column_stack([t, 0 * t, 0 * t]), name="ref")
    yaw = np.radians(1.0) * t  # 1 deg/s heading drift, rotating in place around the path
    est = Trajectory.from_se2(t, np.column_stack([t, 0 * t, yaw]), name="est")
    d = drift(est, ref)
    assert d.final_heading_error_deg == pytest.approx(np.degrees(yaw[-1]), abs=1e-9)
    assert d.final_error == pytest.approx(0.0, abs=1e-12)


def test_rotation_angle_accurate_for_tiny_angles():
    R = geo.rpy_to_matrix(0.0, 0.0, 1e-9)
    assert rotation_angle_deg(R) == pytest.approx(np.degrees(1e-9), rel=1e-6)
    assert rotation_angle_deg(geo.rpy_to_matrix(0.0, 0.0, np.pi)) == pytest.approx(180.0)


# ---------------------------------------------------------------- bad input
def test_bad_input_messages(tmp_path):
    ref = _wiggly(30)
    later = Trajectory(ref.stamps + 1000, ref.positions, ref.quaternions, name="late")
    with pytest.raises(TrajectoryError, match="do not overlap in time"):
        ate(later, ref)
    nan = ref.positions.copy()
    nan[4, 1] = np.nan
    with pytest.raises(TrajectoryError, match="NaN"):
        ate(Trajectory(ref.stamps, nan, ref.quaternions, name="nan"), ref)
    with pytest.raises(TrajectoryError, match="at least 3 needed"):
        ate(ref.subset(np.array([0, 1])), ref)
    unsorted = ref.stamps.copy()
    unsorted[[5, 6]] = unsorted[[6, 5]]
    with pytest.raises(TrajectoryError, match="not strictly increasing"):
        ate(Trajectory(unsorted, ref.positions, ref.quaternions, name="u"), ref)
    # the file readers name the file
    p = tmp_path / "short.tum"
    p.write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n")
    with pytest.raises(TrajectoryError, match="short.tum"):
        read_tum(p)
    q = tmp_path / "bad.relations"
    q.write_text("1 2 3\n")
    with pytest.raises(TrajectoryError, match=r"bad.relations:1"):
        read_relations(q)
    with pytest.raises(TrajectoryError, match="unknown alignment"):
        ate(ref.with_name("e"), ref, align="affine")


def test_relations_known_answer_and_missing(tmp_path):
    t = np.arange(0, 10.0, 1.0)
    poses = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    est = Trajectory.from_se2(t, poses, name="est")
    f = tmp_path / "x.relations"
    # truth: 1 m forward per second and a 0.1 rad turn; estimate has no turn
    f.write_text("0 1 1.0 0 0 0 0 0.1\n2 4 2.0 0.3 0 0 0 0\n")
    r = relations_error(est, read_relations(f))
    np.testing.assert_allclose(r.errors, [0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(r.rot_errors_deg, [np.degrees(0.1), 0.0], atol=1e-9)
    assert r.trans_mean == pytest.approx(0.15) and r.trans_std == pytest.approx(0.15)
    f.write_text("0 1 1.0 0 0 0 0 0\n20 21 1 0 0 0 0 0\n")
    with pytest.raises(TrajectoryError, match="1 of 2 relations"):
        relations_error(est, read_relations(f))
    assert relations_error(est, read_relations(f), allow_missing=True).n_missing == 1


def test_relation_is_expressed_in_frame_of_first_pose(tmp_path):
    # robot heading +y: moving 1 m along world +y is 1 m *forward* in its own frame
    t = np.array([0.0, 1.0, 2.0])
    est = Trajectory.from_se2(t, [[0, 0, np.pi / 2], [0, 1, np.pi / 2], [0, 2, np.pi / 2]], name="e")
    f = tmp_path / "f.relations"
    f.write_text("0 1 1.0 0 0 0 0 0\n")
    assert relations_error(est, read_relations(f)).trans_mean == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------- comparison table
def test_compare_table_and_json():
    ref = _wiggly()
    good = _perturb(ref, sigma=0.01, T_off=T_OFF).with_name("good")
    bad = _perturb(ref, sigma=0.2, seed=5, T_off=T_OFF).with_name("bad")
    c = compare([good, bad], ref, rpe_delta=1.0)
    rows = {r["name"]: r for r in c.rows}
    assert rows["good"]["ate_rmse_m"] < rows["bad"]["ate_rmse_m"]
    assert rows["good"]["ate_rmse_m"] == pytest.approx(ate(good, ref).translation.rmse)
    md = c.to_markdown()
    assert md.count("\n") == 3 and "ATE RMSE" in md and "| good |" in md
    assert json.loads(json.dumps(c.to_dict()))["rows"][1]["name"] == "bad"
    assert "drift" in c.to_text()


def test_results_are_json_serialisable():
    ref = _wiggly()
    est = _perturb(ref, T_off=T_OFF)
    for res in (ate(est, ref), rpe(est, ref), drift(est, ref)):
        d = json.loads(json.dumps(res.to_dict()))
        assert d["settings"]["method"] == "interpolate"


# ---------------------------------------------------------------- evo as an independent reference
@pytest.fixture
def tum_pair(tmp_path):
    ref = _wiggly(400, dt=0.05)
    est = _perturb(ref, T_off=T_OFF, stamp_jitter=0.004)
    est = est.subset(np.arange(0, len(est), 1) % 7 != 3)  # estimate drops some poses
    pr, pe = tmp_path / "ref.tum", tmp_path / "est.tum"
    write_tum(pr, ref)
    write_tum(pe, est)
    return pr, pe


def _evo_pair(pr, pe, max_diff):
    fi = pytest.importorskip("evo.tools.file_interface")
    from evo.core import sync

    r = fi.read_tum_trajectory_file(str(pr))
    e = fi.read_tum_trajectory_file(str(pe))
    return sync.associate_trajectories(r, e, max_diff=max_diff)


def test_ate_matches_evo(tum_pair):
    from_evo = pytest.importorskip("evo.core.metrics")
    pr, pe = tum_pair
    for correct_scale, kind in ((False, "se3"), (True, "sim3")):
        r, e = _evo_pair(pr, pe, 0.01)
        e.align(r, correct_scale=correct_scale)
        ape_t = from_evo.APE(from_evo.PoseRelation.translation_part)
        ape_t.process_data((r, e))
        ape_r = from_evo.APE(from_evo.PoseRelation.rotation_angle_deg)
        ape_r.process_data((r, e))
        nearest = AssociationConfig(method="nearest", max_dt=0.01)
        mine = ate(read_tum(pe), read_tum(pr), align=kind, association=nearest)
        assert mine.translation.n == len(ape_t.error)
        assert mine.translation.rmse == pytest.approx(
            ape_t.get_statistic(from_evo.StatisticsType.rmse), abs=1e-6
        )
        assert mine.translation.max == pytest.approx(
            ape_t.get_statistic(from_evo.StatisticsType.max), abs=1e-6
        )
        np.testing.assert_allclose(mine.errors, ape_t.error, atol=1e-6)
        np.testing.assert_allclose(mine.rot_errors, ape_r.error, atol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(
    "delta,unit,all_pairs",
    [(1, "frames", False), (10, "frames", True), (1.0, "m", False), (2.0, "m", True)],
)
def test_rpe_matches_evo(tum_pair, delta, unit, all_pairs):
    em = pytest.importorskip("evo.core.metrics")
    pr, pe = tum_pair
    r, e = _evo_pair(pr, pe, 0.01)
    evo_unit = em.Unit.frames if unit == "frames" else em.Unit.meters
    out = {}
    for rel in (em.PoseRelation.translation_part, em.PoseRelation.rotation_angle_deg):
        m = em.RPE(rel, delta=delta, delta_unit=evo_unit, all_pairs=all_pairs, pairs_from_reference=True)
        m.process_data((r, e))
        out[rel] = m.error
    nearest = AssociationConfig(method="nearest", max_dt=0.01)
    mine = rpe(read_tum(pe), read_tum(pr), delta=delta, unit=unit, all_pairs=all_pairs, association=nearest)
    assert len(mine.errors) == len(out[em.PoseRelation.translation_part])
    np.testing.assert_allclose(mine.errors, out[em.PoseRelation.translation_part], atol=1e-6)
    np.testing.assert_allclose(mine.rot_errors, out[em.PoseRelation.rotation_angle_deg], atol=1e-6)
    assert mine.translation.rmse == pytest.approx(
        float(np.sqrt(np.mean(out[em.PoseRelation.translation_part] ** 2))), abs=1e-6
    )


# ---------------------------------------------------------------- plots
def test_plots_return_figures_with_aligned_lines():
    from lego_slam.viz.trajectories import covariance_ellipse, plot_errors_over_time, plot_trajectories

    ref = _wiggly()
    est = Trajectory.from_matrices(ref.stamps, T_OFF @ ref.matrices, name="moved")
    fig = plot_trajectories([est], ref, align="se3")
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2
    # aligned: the estimate's line lies on the reference's line
    np.testing.assert_allclose(lines[1].get_xydata(), lines[0].get_xydata(), atol=1e-9)
    fig2 = plot_errors_over_time([ate(est, ref)])
    assert len(fig2.axes[0].get_lines()) == 1
    e = covariance_ellipse([1.0, 2.0], np.diag([4.0, 1.0]), n_sigma=1.0)
    np.testing.assert_allclose(np.abs(e - [1.0, 2.0]).max(0), [2.0, 1.0], atol=1e-2)


def test_all_pairs_selection_matches_brute_force_with_standstills():
    # a path with stops (repeated positions) and uneven steps: the vectorised search
    # must pick exactly what a brute-force argmin picks
    rng = np.random.default_rng(4)
    steps = rng.uniform(0, 0.2, 400) * (rng.uniform(size=400) > 0.3)
    x = np.concatenate([[0.0], np.cumsum(steps)])
    t = Trajectory.from_se2(np.arange(401.0), np.column_stack([x, 0 * x, 0 * x]))
    for delta in (0.5, 1.0, 3.0):
        got = pair_indices(t, delta, "m", all_pairs=True)
        want = []
        for i in range(400):
            d = x[i + 1 :] - x[i]
            c = int(np.argmin(np.abs(d - delta)))
            if abs(d[c] - delta) <= 0.1 * delta:
                want.append((i, i + 1 + c))
        assert got.tolist() == [list(w) for w in want]
