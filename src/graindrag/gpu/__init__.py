"""The CUDA backend: the engine's step on a GPU (``numerics.device = "cuda"``).

``CudaSimulation`` is imported lazily so that ``import graindrag`` never needs CUDA.
"""


def __getattr__(name):
    if name in ("CudaSimulation", "cuda_available"):
        from graindrag.gpu import simulation

        return getattr(simulation, name)
    raise AttributeError(name)
