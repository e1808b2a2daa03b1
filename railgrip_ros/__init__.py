"""railgrip_ros: the ROS 2 Jazzy layer -- thin nodes (sim, driver, recorder, player) around railgrip_core, and
the `railgrip` command.  Only this package imports rclpy."""


def split_ros_args(argv: list[str] | None) -> tuple[list[str], list[str]]:
    """(the command's own arguments, `--ros-args ...` and all after it) of argv (default sys.argv[1:])."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []
