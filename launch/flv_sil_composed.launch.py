"""The flv_ros SIL graph composed in one process: ``flv_sil.launch.py`` with ``compose:=true``.

    ros2 launch flv_ros flv_sil_composed.launch.py timing:=lockstep duration_s:=4.0

Takes the same arguments as ``flv_sil.launch.py`` (timing, vibration_control, duration_s,
record, bag, params_file).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource

from launch import LaunchDescription


def generate_launch_description():
    share = get_package_share_directory("flv_ros")
    main = os.path.join(share, "launch", "flv_sil.launch.py")
    return LaunchDescription([IncludeLaunchDescription(
        PythonLaunchDescriptionSource(main), launch_arguments={"compose": "true"}.items())])
