"""I/O layer: ROS 2 message construction and CDR encoding, MCAP logs, output-path safety.
Imports physics and simulation, never nodes or tools."""
