"""Experiment analysis: the end position rebuilt from the lasers and the pitch geometry, the end
error against the desired path and against the coupled model, the error budget, Tables 3 and 4.

``geometry`` (docs/model.md §9), ``trial`` (reading and aligning a trajectory Recording),
``analyze`` (one trial against the path and the model), ``metrics`` (the tables' quantities) and
``result`` (``olident.analyze`` and its ``Analysis``).
"""
