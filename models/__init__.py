"""The Python side of the models around the plant: the track profiles of the Track FMU, the
Tractor's parameters and body modes, and the four-FMU boom-suspension system they form
(:mod:`sprayboom.models.suspension`); replaying recorded mount motion in place of Track and Tractor
(:mod:`sprayboom.models.mount_replay`); the FMI Cross-Check export of the FMUs (:mod:`sprayboom.models.cross_check`)."""
