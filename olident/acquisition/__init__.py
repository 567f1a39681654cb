"""Acquisition: the recorder, its devices and storage, driving the joints, decoding raw captures
and finding devices. Imports nothing from the analysis side."""
