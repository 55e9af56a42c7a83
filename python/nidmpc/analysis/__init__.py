"""Analysis of loop logs: the paper's metrics, the sweep's table, and the figures."""
