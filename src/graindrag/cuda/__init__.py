"""The CUDA backend: the engine's step on a GPU (``Simulation(..., device="cuda")``,
``numerics.device = "cuda"``).

``engine.CudaEngine`` runs the step as the CUDA kernels of ``graindrag.kernels.cuda``,
which it imports when it starts (Numba's CUDA target is the optional [cuda] extra), so
that importing this package never needs CUDA.
"""

from graindrag.cuda.engine import CudaEngine, cuda_available

__all__ = ["CudaEngine", "cuda_available"]
