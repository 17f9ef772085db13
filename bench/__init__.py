"""Acceptance benchmarks (`make bench`). Each module has ``main(out_dir) -> dict``."""
