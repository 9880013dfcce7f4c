"""The design pipeline: excitation, FRF estimation, fitting, H-infinity, beta iteration, export."""
