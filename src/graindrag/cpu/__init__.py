"""The CPU engine (``device="cpu"``): Numba-threaded kernels on the host's arrays."""
