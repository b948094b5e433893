"""Reading and writing files: motion capture, calibrations, sessions, exports."""
