//! Outputs of a run: summary.json, timeseries.csv, plots, MCAP (not yet implemented).
