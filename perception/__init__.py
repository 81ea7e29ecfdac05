"""Camera images to measurements and object poses (OpenCV)."""
