"""slime-sim: a scene run headless, without ROS, its results and logs left on disk."""
