"""The package's command lines (``ros2 run ebrake_bringup <name>``; ``scripts/<name>.py`` in a checkout)."""
