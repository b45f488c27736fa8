"""Configuration, runs, sweeps, metrics, reports, plots and videos."""
