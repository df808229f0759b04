"""One closed-loop landing on a full ROS 2 install: simulator, estimator and controller in lockstep.

    ros2 launch ebrake_bringup landing.launch.py scenario:=OffSplit policy:=probe seed:=3

Each node reads its package's parameter file (config/*.yaml), then the launch arguments. The simulator is the
clock (use_sim_time false, it refuses true); the estimator and the controller run on its /clock. It starts step 0
once both have subscribed to its measurements (min_subscribers 2) and exits at the end of the roll; the other two
keep running until Ctrl-C. Record with ``ros2 bag record -a`` beside it, or use ``scripts/run_landing.py``, which
adds the recorder, a private ROS domain and the report.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = (
    ("scenario", "DSW", "runway: a Table I name (Dry, ..., DSW), an off-family one (OffSplit, ...) or a YAML path"),
    ("policy", "mlp", "controller set-point policy: mlp, oracle, fixed, uncertainty_aware, kalman, rls or probe"),
    ("seed", "0", "seed of the sensor noise and of the MC-dropout masks"),
    ("kind", "mlp", "estimator: mlp (the MC-dropout ensemble), or rls with policy:=rls"),
)


def _parameter_file(package: str, name: str) -> PathJoinSubstitution:
    return PathJoinSubstitution([FindPackageShare(package), "config", name])


def generate_launch_description() -> LaunchDescription:
    scenario, policy, seed, kind = (LaunchConfiguration(name) for name, _, _ in ARGUMENTS)
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(name, default_value=default, description=text)
                for name, default, text in ARGUMENTS
            ),
            Node(
                package="ebrake_estimator",
                executable="estimator_node",
                name="estimator",
                parameters=[
                    _parameter_file("ebrake_estimator", "estimator.yaml"),
                    {"use_sim_time": True, "seed": seed, "kind": kind},
                ],
            ),
            Node(
                package="ebrake_controller",
                executable="controller_node",
                name="controller",
                parameters=[
                    _parameter_file("ebrake_controller", "controller.yaml"),
                    {"use_sim_time": True, "policy": policy},
                ],
            ),
            Node(
                package="ebrake_sim",
                executable="sim_node",
                name="sim",
                parameters=[
                    _parameter_file("ebrake_sim", "sim.yaml"),
                    {"use_sim_time": False, "scenario": scenario, "seed": seed, "min_subscribers": 2},
                ],
            ),
        ]
    )
