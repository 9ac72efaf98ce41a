"""Simulator throughput, in-process and over zenoh: `python bench/sim.py` (same as `orch sim bench`)."""
import sys
from pathlib import Path

if sys.path and Path(sys.path[0]).resolve() == Path(__file__).resolve().parent:
    del sys.path[0]  # run as a script: this folder's sim.py would shadow the sim package

from sim.bench import run_benchmark

if __name__ == "__main__":
    run_benchmark()
