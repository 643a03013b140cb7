"""mavlink_bridge."""
