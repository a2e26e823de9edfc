"""XC Ski Lab: cross-country skiing analysis (simulation, DTW baselines, pole IMU)."""

__version__ = "0.1.0"
