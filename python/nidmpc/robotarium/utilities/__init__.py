"""The ``rps.utilities`` modules of the Robotarium Python simulator 2.1, on nidmpc.

``transformations``, ``controllers`` and ``misc`` hold every public name of rps 2.1's modules of
the same names, with rps 2.1's defaults and semantics, plus nidmpc's PMPC mappings in
``transformations``. Barrier certificates and graph Laplacians stay rps's own
(``rps.utilities.barrier_certificates``, ``rps.utilities.graph``). See ``docs/robotarium.md``.
"""
