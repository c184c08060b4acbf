"""locoadapt.tasks."""
