"""Vibration estimation: NUFFT start, shared-phase EKF, relative depth, scene frequency."""
