"""olident: identify overhead-line stiffness and damping from free-vibration tests and check line-robot
trajectories against a rigid–flexible coupled model."""
__version__ = "0.1.0"
