"""Experiment analysis: X2/Y2 rebuilt from the pitch geometry, error metrics, tables.

So far the pure core: ``geometry`` (docs/model.md §9) and ``metrics`` (Table 3/4 quantities). Reading
trajectory Recordings, stream alignment, the model comparison and ``olident analyze`` follow.
"""
