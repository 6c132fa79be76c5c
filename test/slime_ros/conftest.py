"""Every ROS test run gets its own random ROS_DOMAIN_ID and localhost-only
discovery (set before rclpy loads), so parallel runs and other machines never
cross-talk; child processes inherit both."""
import os
import random
import time

os.environ['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randrange(1, 101))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
