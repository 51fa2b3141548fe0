"""Physics layer: ROS-free, imports nothing from control, io, nodes or tools."""
