"""Sliding mode wheel-slip controller with selectable set-point policies."""
