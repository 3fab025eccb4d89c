"""The NLP backends, each returning a :class:`~jaxocp.solvers.result.RawResult`: IPOPT with sparse JAX
derivatives (:mod:`~jaxocp.solvers.ipopt`, the reference), the batched JAX interior point
(:mod:`~jaxocp.solvers.ipm`, with :mod:`~jaxocp.solvers.batching` and :mod:`~jaxocp.solvers.continuous`) and the
augmented Lagrangian (:mod:`~jaxocp.solvers.al`, fast and approximate); :mod:`~jaxocp.solvers.phases` combines
their results. :func:`jaxocp.solve` (:mod:`jaxocp.pipeline`) is the entry point."""
