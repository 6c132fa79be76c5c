"""The ROS 2 node (sim_node), its entry point and the send_keyframe client: the solver on a live ROS graph."""
