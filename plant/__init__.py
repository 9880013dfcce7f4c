"""Python side of the BoomPlant FMU: its parameters, a linearisation, and running the FMU."""
