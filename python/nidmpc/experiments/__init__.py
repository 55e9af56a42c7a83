"""Experiments built on the loop: the paper's Sec. V (:mod:`nidmpc.experiments.paper`)."""
