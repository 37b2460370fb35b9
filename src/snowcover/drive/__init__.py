"""Recorded drives, snowed: a LiDAR's sweeps and a camera's frames, calibrated and posed."""
