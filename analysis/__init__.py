"""Analysis of co-simulation results: metrics, tables against the paper, figures, reports (never imports cosim)."""
