"""Point models used by the study-runner tests (importable by spawned workers)."""
