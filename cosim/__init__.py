"""The co-simulation engine: FMUs as components (:mod:`sprayboom.cosim.component`), systems and their
checks (:mod:`sprayboom.cosim.system`), SSP files (:mod:`sprayboom.cosim.ssp`), external inputs, the fixed-step
master (:mod:`sprayboom.cosim.master`), the plan of its steps (:mod:`sprayboom.cosim.plan`), its C stepping kernel (:mod:`sprayboom.cosim.kernel`), where the rows go
(:mod:`sprayboom.cosim.results`) and many runs on dask.distributed (:mod:`sprayboom.cosim.cluster`, and
:mod:`sprayboom.cosim.parallel` for an ordered list of jobs). It knows no model of this project: any
FMI 2.0 or 3.0 co-simulation FMU runs in it."""
