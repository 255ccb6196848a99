"""quadturn: turning control for trotting quadrupeds (Lee & Park, HUNTER) as an FMI 2.0 co-simulation."""

__version__ = "0.2.0"
