"""Analyses on the model chain: sensitivity, sweeps, robust K, calibration, grad check."""
