"""What a run publishes (topics, types, QoS, the messages of a step) and how solver objects convert to ROS messages: the lowest layer over the solver."""
