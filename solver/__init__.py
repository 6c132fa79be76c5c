"""slime_ros solver: viscoelastic particles (SPH blended with lagged shape
matching), numpy + numba only, so that it runs and is tested without ROS."""
