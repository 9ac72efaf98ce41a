"""Simulator throughput, in-process and over zenoh: `python bench/sim.py` (same as `orch sim bench`)."""
from sim.bench import run_benchmark

if __name__ == "__main__":
    run_benchmark()
