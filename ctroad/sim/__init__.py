"""The pass test in one process: the scripted user and the deterministic runner."""
