"""The channel twin: room geometry, propagation paths, LTE estimation and impairments."""
