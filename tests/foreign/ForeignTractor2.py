"""The FMI 2 twin of ForeignTractor3 (pythonfmu): our Tractor inside, other names and units. pythonfmu
declares no units, so the SSP file's connectors give them (mm, km/h, mrad, mrad/s)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from wrapped_tractor import INPUTS, OUTPUTS, WrapsInnerTractor


class ForeignTractor2(WrapsInnerTractor, Fmi2Slave):
    author = "sprayboom tests"
    description = "Our Tractor with other names and units, exported by pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in OUTPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        self.inner = None
        self.start_time = 0.0

    def setup_experiment(self, start_time, *args, **kwargs):
        self.start_time = start_time

    def set_real(self, vrs, values):
        super().set_real(vrs, values)
        if self.inner is not None:
            self._refresh()
