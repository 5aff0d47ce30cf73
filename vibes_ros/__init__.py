"""vibes_ros: vibration-induced event streams for static scenes, with motion compensation."""

__version__ = '0.1.0'
