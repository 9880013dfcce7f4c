"""The FMI 2 twin of ForeignTractor3 (pythonfmu): our Tractor inside, other names and units. pythonfmu
declares no units, so the SSP file's connectors give them (mm, km/h, mrad, mrad/s)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from wrapped_tractor import INPUTS, OUTPUTS, InnerTractor


class ForeignTractor2(Fmi2Slave):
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

    def enter_initialization_mode(self):
        self.inner = InnerTractor(self.resources, self.instance_name)
        self.inner.start(self.start_time)  # outputs once the host has set the inputs (set_real)

    def set_real(self, vrs, values):
        super().set_real(vrs, values)
        if self.inner is not None:
            self._refresh()

    def _refresh(self):
        self.inner.set_inputs({n: getattr(self, n) for n in INPUTS})
        for name, value in self.inner.outputs().items():
            setattr(self, name, value)

    def exit_initialization_mode(self):
        self.inner.exit_initialization()
        self._refresh()

    def do_step(self, current_time, step_size):
        self._refresh()
        self.inner.step(current_time, step_size)
        for name, value in self.inner.outputs().items():
            setattr(self, name, value)
        return True

    def terminate(self):
        if self.inner is not None:
            self.inner.close()
            self.inner = None
