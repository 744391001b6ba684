"""Control-aware motion planning for an aerial manipulator (Tognon et al., RA-L 2018) as a ROS 2 package.

`core/` is the ROS-free mathematics, `ros/` the nodes, `commands/` the `aerial-cap` subcommands.
"""
