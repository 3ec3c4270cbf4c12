"""``lego-slam markers``: a recording's camera images → ArUco marker map, camera and robot trajectories.

Writes into ``--out DIR``: ``markers.csv`` (id, x, y, z, qx, qy, qz, qw),
``markers.yaml`` (the same with dictionary, size, frame and run settings),
``camera.tum`` (optical frame in the map) and ``base.tum`` (the robot's base
frame, via the recording's static TF chain to the camera's optical frame; the
base is found in the TF tree or named with ``--base-frame``), and ``bag/`` — a ROS 2 bag with the
marker frames on ``/tf_static``, a ``/markers`` MarkerArray (both latched)
and the camera pose, for RViz2 or Foxglove.  The camera is localised in 6 DOF frame by
frame, then all poses are smoothed together with a constant-velocity prior
(``--no-smooth``: frame by frame only).  ``--planar`` localises the robot with three
degrees of freedom on the floor (and a motion prior).  ``--baseline`` runs the report's ``updateMap``
(Listing 3) instead of the bundle-adjusted mapper.  ``--motion SOURCE``
keeps the robot's own motion between keyframes as a relative-pose prior of
the bundle adjustment (and starts the map from it): ``gyro`` (wheel odometry
with the gyro's heading), ``wheels``, ``lidar`` (ICP odometry) or ``slam`` (the
lidar pose-graph SLAM of ``lego-slam slam``: loop-closed, the wheels' scale estimated) — needed when
the camera never sees the two ends of its drive together (``room_loop``);
the map then uses the camera *and* that odometry.  The map, ``camera.tum``,
``base.tum`` and the bag are all in one frame, ``marker_map``
(:data:`lego_slam.marker_slam.MARKER_MAP_FRAME`), z up: origin the centre of the
first marker seen, z the vertical (that marker's y axis, a wall marker), x that
marker's x axis made horizontal.  The folder is written as a whole (built beside
``DIR``, renamed into place); an existing ``DIR`` that is not an earlier output is refused.

The camera is the recording's only one (``--image-topic`` and
``--camera-info-topic`` choose among several; the camera info beside the
images is taken by default).  The dictionary and marker side come from
``--dictionary`` / ``--size``, else from the world file (``--world``, or the
one the recording's ``truth.yaml`` names); else the dictionary is detected
on a few frames and the size is refused (see :mod:`._marker_setup`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from ..core.atomic import atomic_path, check_output_folder
from ..core.errors import ConfigError
from ..core.trajectory import dropped_line, write_tum
from ..io import open_recording
from ..io.frames import robot_scans
from ..io.robots import profile_for_recording
from ..odometry import DiffDriveParams, odometry_from_joints
from ._checks import (
    add_frame_options,
    add_topic_options,
    at_least,
    positive,
    positive_float_up_to,
    positive_int,
    warn_notes,
    warn_recording,
)
from ._marker_setup import recorded_world, world_markers

COMMAND = "markers"
HELP = "map ArUco markers from a recording's camera and localise the camera/robot against them"
INPUTS = ("source", "world")
FOLDERS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", metavar="SOURCE", help="recording with colour images + camera_info")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--baseline", action="store_true", help="the report's Listing 3 mapper only")
    parser.add_argument(
        "--dictionary",
        help="ArUco dictionary, e.g. DICT_4X4_100 (default: the world's, else detected on a few frames)",
    )
    parser.add_argument(
        "--size",
        type=positive_float_up_to(10.0),
        help="marker side (the black square) in metres, at most 10 (default: the world's; "
        "without a world it must be given)",
    )
    parser.add_argument(
        "--world",
        metavar="FILE",
        help="world YAML whose markers: section gives the dictionary and size "
        "(default: the world named by the recording's truth.yaml, if any)",
    )
    parser.add_argument("--step", type=positive_int, default=1, help="use every n-th image (default 1)")
    parser.add_argument(
        "--keyframe-step", type=positive_int, help="bundle-adjust every n-th frame (default: ≤150 frames)"
    )
    parser.add_argument("--constrain", action="store_true",
                        help="markers at one height, upright, on flat vertical walls (priors in the optimisation)")  # fmt: skip
    parser.add_argument("--drop-inconsistent", action="store_true",
                        help="leave out ids seen at two places instead of stopping")  # fmt: skip
    parser.add_argument("--planar", action="store_true",
                        help="localise the robot on a flat floor: (x, y, yaw) per frame with a motion prior")  # fmt: skip
    parser.add_argument("--motion", choices=("slam", "gyro", "wheels", "lidar"),
                        help="robot motion (odometry) as a prior between keyframes of the map")  # fmt: skip
    parser.add_argument("--no-smooth", action="store_true",
                        help="6-DOF poses frame by frame only (no constant-velocity smoother over all frames)")  # fmt: skip
    parser.add_argument("--no-bag", action="store_true", help="do not write the bag")
    add_topic_options(parser, ("image", "camera_info"))
    add_frame_options(parser)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar (warnings still show)")


def run(args: argparse.Namespace) -> int:
    from ..marker_slam import (  # cv2 + scipy: slow to import
        BundleConfig,
        MapperConfig,
        baseline_map,
        build_marker_map,
        localize,
        localize_planar,
        observe_recording,
        smooth_localization,
    )
    from ..marker_slam.export import (  # cv2 + scipy: lego_slam.marker_slam's __init__ imports them
        write_marker_map_bag,
        write_markers_csv,
        write_markers_yaml,
    )
    from ..marker_slam.observe import recording_camera  # cv2: lego_slam.marker_slam's __init__ imports it

    if args.baseline and args.motion:
        raise ConfigError("--motion needs the bundle-adjusted mapper; drop --baseline")
    check_output_folder(args.out, ("markers.yaml",))  # before the long detection
    positive("--size", args.size, allow_inf=False)
    at_least("--step", args.step, 1)
    at_least("--keyframe-step", args.keyframe_step, 1)
    rec = open_recording(args.source)
    warnings = warn_recording(COMMAND, rec)
    camera = recording_camera(rec, args.image_topic, args.camera_info_topic, args.base_frame)
    dictionary, size, sources, notes = _marker_setup(args, rec, camera)
    warnings += warn_notes(COMMAND, [camera.note, *notes])
    obs = observe_recording(rec, size, dictionary, step=args.step, camera=camera, progress=not args.quiet)
    out = Path(args.out)
    run_info = {"source": str(args.source), "frames": obs.n_frames, "sightings": len(obs), "step": args.step}
    run_info.update(sources)
    if args.baseline:
        res = baseline_map(obs)
        mm = res.map
    else:
        kw, noise = {}, {}
        if args.motion:
            M, motion_noise = _motion(rec, obs, args.motion)
            kw, noise = dict(init=M, motion=M), dict(motion_noise=motion_noise)
            run_info["motion"] = args.motion
        config = MapperConfig(
            bundle=BundleConfig(common_height=args.constrain, vertical=args.constrain),
            keyframe_step=args.keyframe_step,
            on_inconsistent="drop" if args.drop_inconsistent else "raise",
            walls=args.constrain,
            **noise,
        )
        res = build_marker_map(obs, config, **kw)
        mm = res.map
        run_info.update(rms_px=res.bundle.rms_final, keyframes=len(res.keyframes),
                        dropped=res.dropped, inconsistent=list(res.inconsistent.values()))  # fmt: skip
    loc = localize(obs, mm)
    if not args.no_smooth:
        loc = smooth_localization(obs, mm, loc)
    run_info["smoothed"] = not args.no_smooth
    if args.planar:
        loc = localize_planar(obs, mm, loc)
    run_info["located_frames"] = int(loc.located.sum())
    tracks = {}
    if loc.located.sum() >= 1:
        for name, traj in (("camera.tum", loc.camera_trajectory()), ("base.tum", loc.base_trajectory())):
            tracks[name], dropped = traj.increasing()  # the kit's rule for stamps that go backwards
            if dropped:
                line = dropped_line(f"{Path(args.source).name} {name}", dropped, len(traj))
                print(f"lego-slam {COMMAND}: warning: {line}", file=sys.stderr)
                warnings.append(line)
    run_info["warnings"] = warnings
    with atomic_path(out, directory=True) as tmp:  # only once there is something to write
        tmp.mkdir()
        write_markers_csv(tmp / "markers.csv", mm)
        write_markers_yaml(tmp / "markers.yaml", mm, run_info)
        for name, traj in tracks.items():
            write_tum(tmp / name, traj)
        if not args.no_bag:
            write_marker_map_bag(tmp / "bag", mm, float(obs.stamps[0]) if obs.n_frames else 0.0, loc)
    print(f"{len(mm)} markers ({mm.method}), {int(loc.located.sum())}/{obs.n_frames} frames located → {out}")
    for msg in run_info.get("inconsistent", []):
        print(f"warning: {msg}", file=sys.stderr)
    return 0


def _marker_setup(args: argparse.Namespace, rec, camera) -> tuple[str, float, dict, list[str]]:
    """``(dictionary, size, sources, notes)``: the options, else the world's, else (dictionary) detected.

    ``sources`` says where each came from (for ``markers.yaml``), ``notes``
    tells the user of every value the command line did not give.
    """
    from ..aruco.choose import detect_dictionary, sample_pairs  # cv2: slow to import

    world = None
    if args.world:
        world = world_markers(args.world)
    elif args.size is None or args.dictionary is None:
        found = recorded_world(rec.path)
        if found is not None:
            with contextlib.suppress(ConfigError):  # a world without one kind of marker: as if none
                world = world_markers(found, f"{found} (the world of {rec.path.name}'s truth.yaml)")
    size = args.size if args.size is not None else (world.size if world else None)
    if size is None:
        raise ConfigError(
            f"{rec.path.name}: the marker size is not known (no --world, no truth.yaml naming a world "
            "with markers); give --size METRES, the side of the black square"
        )
    sources = {"size_from": "--size", "dictionary_from": "--dictionary"}
    taken = []  # what the world gave
    if args.size is None:
        taken.append(f"marker size {size:g} m")
        sources["size_from"] = world.source
    dictionary = args.dictionary or (world.dictionary if world else None)
    if args.dictionary is None and dictionary is not None:
        taken.append(f"ArUco dictionary {dictionary}")
        sources["dictionary_from"] = world.source
    notes = [f"{' and '.join(taken)} from {world.source}"] if taken else []
    if dictionary is None:
        images = camera.images
        sample = [img for _, img in images.frames(sample_pairs(len(images)))]
        choice = detect_dictionary(sample, source=f"{rec.path.name} ({images.topic})")
        dictionary = choice.name
        notes.append(choice.describe())
        sources["dictionary_from"] = f"detected on {choice.frames} frames"
    return dictionary, float(size), sources, notes


def _motion(rec, obs, source: str):
    """(F, 4, 4) camera poses from the recording's odometry ``source`` and its noise preset."""
    from ..marker_slam import motion as m  # cv2 + scipy: slow to import

    if source == "slam":
        from ..slam.pipeline import run_slam  # scipy: slow to import

        return m.camera_motion(obs, run_slam(rec).trajectory), m.SLAM
    if source == "gyro":
        from ..slam.pipeline import wheel_gyro_odometry  # scipy: slow to import

        return m.camera_motion(obs, wheel_gyro_odometry(rec)), m.WHEELS_GYRO
    if source == "wheels":
        joints = rec.joints()
        profile = profile_for_recording(rec)
        params = DiffDriveParams.from_mapping(profile.robot, source=str(profile.path))
        left, right = profile.joints
        return m.camera_motion(obs, odometry_from_joints(joints, params, left=left, right=right)), m.WHEELS
    from ..icp.odometry import lidar_odometry  # scipy: slow to import
    from ..slam.pipeline import odometry_prior  # scipy: slow to import

    scans = rec.scan()
    upright, mount = robot_scans(rec, scans)
    lidar = lidar_odometry(upright, odom_poses=odometry_prior(rec, scans), mount=mount)
    return m.camera_motion(obs, lidar.trajectory), m.LIDAR
