"""viser UI: draws runtime snapshots and sends commands. The only place that imports viser."""
