"""Calibration of the kinematic model to measured tip paths: problem, fit, identifiability, data, output, plot."""
