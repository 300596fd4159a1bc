"""The node runtime: the Zenoh session, the node shell, settings, ROS message helpers, TF, typed clients, router."""
