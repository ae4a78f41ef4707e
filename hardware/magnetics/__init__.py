"""Rotating-field synthesis (paper Fig. S3) and Helmholtz coil calibration (Table S3)."""
