"""Contact detection: the broad phase and the narrow-phase kernels."""
