"""The lab layer: experiment files, the runner and its executors, bench, CI check, CLI, pictures."""
