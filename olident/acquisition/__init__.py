"""Acquisition: device protocols, transports, the recorder and the simulated rig.

Imports nothing from the analysis side. So far: the WitMotion protocols (``witmotion``).
"""
