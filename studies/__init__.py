"""Applications built on the pipeline: validation of a controller on the nonlinear plant, the
beta trade-off study, and the larger studies (campaigns, dose) that run many co-simulations.
They return data; :mod:`sprayboom.reporting` writes their files."""
