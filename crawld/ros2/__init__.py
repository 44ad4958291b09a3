"""`crawld ros2`: the daemon's zenoh keys as ROS 2 topics over DDS (docs/ros2.md). A client of
the daemon like `crawld ctl`: it imports the link, the config and the robot seam, never the
daemon's internals."""
