"""The CUDA backend: the engine's step on a GPU (``Simulation(..., device="cuda")``,
``numerics.device = "cuda"``).

``engine.CudaEngine`` runs the step as the CUDA kernels of ``graindrag.kernels.cuda``;
it is imported lazily so that ``import graindrag`` never needs CUDA.
"""


def __getattr__(name):
    if name in ("CudaEngine", "cuda_available"):
        from graindrag.cuda import engine

        return getattr(engine, name)
    raise AttributeError(name)
