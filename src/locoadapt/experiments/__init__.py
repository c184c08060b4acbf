"""locoadapt.experiments."""
