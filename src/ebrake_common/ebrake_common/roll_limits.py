"""What every node may assume about a roll, whoever simulates it."""

MAX_TIME_S = 3600.0
"""Longest roll the simulator node runs (upper end of its ``max_time``), s: no plant time lies beyond it."""
