"""The recorder's devices: each reads one sensor over its transport and emits time-stamped rows."""
