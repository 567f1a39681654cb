"""Experiment analysis (issue 5): X2/Y2 rebuilt from the pitch geometry, error metrics, tables.

So far the pure core: ``geometry`` (MODEL.md §9) and ``metrics`` (Table 3/4 quantities). Reading
trajectory Recordings, stream alignment, the model comparison and ``olident analyze`` follow.
"""
