"""The configuration: every key declared once (type, range, default, meaning), one layered
loader (defaults YAML -> user file -> overrides / ROS params)."""
