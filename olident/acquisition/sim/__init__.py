"""Simulated devices that speak the real bytes over real transports (pseudo-terminals, UDP on
127.0.0.1, python-can's virtual bus), for tests and the hardware-free rig."""
