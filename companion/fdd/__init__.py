"""Fault detection and diagnosis (Section 4.5): UKF parameter estimation of the motors'
loss of effectiveness (52) and the decision rule that detects, isolates and identifies."""
