"""Everything jaxocp keeps between processes, behind one small interface (private: no user calls it directly).

* :mod:`~jaxocp._cache.folders`: where (XLA's compile cache and jaxocp's store beside it), atomic writes, what
  the folders hold and clearing them (``jaxocp cache``);
* :mod:`~jaxocp._cache.keys`: the keys everything is stored under (code, host, function, solve structure);
* :mod:`~jaxocp._cache.traces`: jitted functions whose traces are stored (``jax.export``);
* :mod:`~jaxocp._cache.executables`: their compiled executables, and the CLI's prefetch of them;
* :mod:`~jaxocp._cache.solves`: compiled solver executables of this process;
* :mod:`~jaxocp._cache.loaded`: the executables a process keeps, released least recently used first before it
  runs out of memory mappings;
* :mod:`~jaxocp._cache.arrays`: small arrays computed once per model (the probed sparsity patterns);
* :mod:`~jaxocp._cache.stats`: one record of the seconds and counts of all of these.

Each layer has a measured reason (a warm ``jaxocp solve r3m2`` at about twice ``import jaxocp`` instead of
25-33 s): see the README's start-up figures.
"""
