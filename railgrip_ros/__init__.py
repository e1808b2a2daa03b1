"""railgrip_ros: the ROS 2 Jazzy layer -- thin nodes (sim, driver, recorder, player) around railgrip_core, and
the `railgrip` command.  Only this package imports rclpy."""
