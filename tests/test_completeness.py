"""What a bag lacks of what the simulator published, told by topic, count and steps (no ROS)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Writer

from ebrake_bringup.bag import make_typestore
from ebrake_bringup.completeness import TopicLoss, bag_losses, missing_runs, published_steps

ROOT = Path(__file__).resolve().parents[1]
TYPESTORE = make_typestore({"ebrake_msgs": ROOT / "src" / "ebrake_msgs" / "msg"})
RATE_HZ = 1000.0
LAST_STEP = 49
"""The roll of these bags: steps 0..49 at 1 kHz."""


def test_published_steps_follow_the_simulators_schedule():
    assert published_steps(50, 1, 49).tolist() == list(range(50))
    # Every 10 steps below the last, then the last: 0, 10, 20, 30, 40 and 49.
    assert published_steps(6, 10, 49).tolist() == [0, 10, 20, 30, 40, 49]
    assert published_steps(6, 10, 50).tolist() == [0, 10, 20, 30, 40, 50]
    assert published_steps(1, 100, 0).tolist() == [0]
    # A count the schedule cannot give: the steps are not told.
    assert published_steps(7, 10, 49) is None
    assert published_steps(50, 0, 49) is None


def test_missing_runs_join_neighbours_in_the_schedule():
    expected = np.array([0, 10, 20, 30, 40, 49])
    assert missing_runs(expected, np.array([0, 10, 40])) == ((20, 30), (49, 49))
    assert missing_runs(expected, expected) == ()
    assert missing_runs(expected, np.array([], dtype=np.int64)) == ((0, 49),)


def _header(k: int):
    Header = TYPESTORE.types["std_msgs/msg/Header"]
    Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
    return Header(stamp=Time(sec=0, nanosec=k * 1_000_000), frame_id="")


def _speed(k: int):
    return TYPESTORE.types["ebrake_msgs/msg/GroundSpeed"](header=_header(k), step=k, speed=50.0 - k)


def _clock(k: int):
    Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
    return TYPESTORE.types["rosgraph_msgs/msg/Clock"](clock=Time(sec=0, nanosec=k * 1_000_000))


def _write(path: Path, topics: dict[str, tuple[object, list[int]]]) -> None:
    """A bag holding, per topic, the messages ``make(k)`` of the listed steps (in that order)."""
    with Writer(path, version=9) as writer:
        for topic, (make, steps) in topics.items():
            connection = writer.add_connection(topic, make(0).__msgtype__, typestore=TYPESTORE)
            for k in steps:
                msg = make(k)
                writer.write(connection, 1_700_000_000_000_000_000 + k, TYPESTORE.serialize_cdr(msg, msg.__msgtype__))


def test_a_bag_holding_the_whole_roll_lacks_nothing(tmp_path):
    _write(tmp_path / "bag", {"/ground_speed": (_speed, list(range(50))), "/clock": (_clock, [0, 10, 20, 30, 40, 49])})
    published = {"/ground_speed": (50, 1), "/clock": (6, 10)}
    assert bag_losses(tmp_path / "bag", published, LAST_STEP, RATE_HZ) == {}


def test_lost_messages_are_named_by_topic_count_and_steps(tmp_path):
    lost_speed = set(range(20, 30)) | set(range(45, 50))
    speed_steps = [k for k in range(50) if k not in lost_speed]
    speed_steps.insert(5, 3)  # a duplicate does not hide a loss
    _write(
        tmp_path / "bag",
        {"/ground_speed": (_speed, speed_steps), "/clock": (_clock, [0, 10, 20]), "/wheel_states": (_speed, [])},
    )
    published = {
        "/ground_speed": (50, 1),
        "/clock": (6, 10),
        "/wheel_states": (50, 1),
        "/ground_truth": (50, 1),  # not in the bag at all
    }
    losses = bag_losses(tmp_path / "bag", published, LAST_STEP, RATE_HZ)
    assert losses == {
        "/ground_speed": TopicLoss("/ground_speed", 50, 15, ((20, 29), (45, 49))),
        "/clock": TopicLoss("/clock", 6, 3, ((30, 49),)),
        "/wheel_states": TopicLoss("/wheel_states", 50, 50, ((0, 49),)),
        "/ground_truth": TopicLoss("/ground_truth", 50, 50, ((0, 49),)),
    }
    assert str(losses["/ground_speed"]) == "/ground_speed: 15 of 50 missing (steps 20-29, 45-49)"
    assert str(TopicLoss("/sim_status", 6, 1, ((49, 49),))) == "/sim_status: 1 of 6 missing (step 49)"
