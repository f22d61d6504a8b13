"""liftbench: judge mesoscopic traffic models against SUMO micro and kinematic-wave theory."""

__version__ = "0.1.0"
