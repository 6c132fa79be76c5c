"""slime_ros: the ROS 2 layer over the solver. Importing it needs no ROS; the
modules that talk to ROS import rclpy themselves."""
