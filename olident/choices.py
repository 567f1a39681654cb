"""The names a user chooses from, on the command line and in the API: fit methods, record formats,
compensation strategies, forcing models, experiments, spans, the simulation config's keys.

This is their only home, and it imports nothing: ``olident --help`` builds every sub-command's
parser from it without loading a stage (numpy, pandas, scipy, python-can, reportlab). Each stage
takes its names from here.
"""
from __future__ import annotations

METHODS = ("nls", "logdec", "hilbert", "ode")            # olident.identify.methods
DAMPING_MODELS = ("viscous", "coulomb")                  # olident.identify.friction

# record format -> the file extensions read as it (olident.io.formats)
FORMATS = {"csv": (".csv", ".txt", ".tsv", ".dat"), "lvm": (".lvm",), "tdms": (".tdms",), "mat": (".mat",),
           "hdf5": (".h5", ".hdf5", ".hdf", ".he5"), "parquet": (".parquet", ".pq"),
           "feather": (".feather", ".arrow", ".ipc"), "wav": (".wav",)}

STRATEGIES = ("original", "adjust1", "adjust2", "zv", "zvd", "period")   # olident.model.coupled
FORCING_MODELS = ("paper", "newton")                                     # olident.model.forcing
SPANS_M = (2, 10)                                                        # olident.model.simulate
CONFIG_FIELDS = {"arm": ("m0_kg", "m2_kg", "m3_kg", "l2_m", "l3_m"), "line": ("k_N_m", "c_Ns_m", "mass_kg"),
                 "plan": ("start_deg", "end_deg", "duration_s", "node_s"),
                 "span": ("support_to_robot_m", "dH_max_m"), "simulation": ("dt_s", "tail_s")}
CONFIG_KEYS = "; ".join(f"[{s}] {' '.join(f)}" for s, f in CONFIG_FIELDS.items())

EXPERIMENTS = ("free-vibration", "trajectory")                           # olident.acquisition.record
