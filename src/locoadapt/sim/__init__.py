"""locoadapt.sim."""
