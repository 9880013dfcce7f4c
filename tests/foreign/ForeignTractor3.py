"""A tractor FMU from another exporter (pythonfmu3, FMI 3), with its own names and units: our
Tractor inside (wrapped_tractor.py), its wheel inputs and mount outputs in the units units.json
gives (mm, km/h, mrad, mrad/s; or m, m/s, rad, rad/s), declared in its UnitDefinitions."""

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Unit

from wrapped_tractor import INPUTS, OUTPUTS, WrapsInnerTractor, units


class ForeignTractor3(WrapsInnerTractor, Fmi3Slave):
    author = "sprayboom tests"
    description = "Our Tractor with other names and units, exported by pythonfmu3"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        table = units(self.resources)
        self.register_units([Unit(name, factor=factor, **exponents) for name, factor, exponents in table.values()])
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        for name, (_, quantity) in INPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.input, start=0.0, unit=table[quantity][0]))
        for name, (_, quantity) in OUTPUTS.items():
            setattr(self, name, 0.0)
            self.register_variable(Float64(name, causality=Fmi3Causality.output, unit=table[quantity][0]))
        self.inner = None
        self.start_time = 0.0

    def setup_experiment(self, start_time):
        self.start_time = start_time

    def set_float64(self, vrs, values):
        super().set_float64(vrs, values)
        if self.inner is not None:  # the outputs follow the inputs at once, as our Tractor's do
            self._refresh()
