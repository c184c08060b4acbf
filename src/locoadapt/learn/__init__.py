"""locoadapt.learn."""
