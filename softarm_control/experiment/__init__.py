"""The paper's experiments without ROS: procedure, scoring, plots, progress."""
