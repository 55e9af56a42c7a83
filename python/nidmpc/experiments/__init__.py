"""Experiments built on the loop: the paper's Sec. V (:mod:`nidmpc.experiments.paper`), and where
a sweep's runs go, this process, a process pool or a Dask cluster
(:mod:`nidmpc.experiments.executor`)."""
