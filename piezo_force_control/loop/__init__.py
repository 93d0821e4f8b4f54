"""The loop logic of the nodes (ROS-free): step matching, timing, control and observer loops."""
