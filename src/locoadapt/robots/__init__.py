"""Robot models: each robot is a package holding its MJCF and a ``constants`` module."""
