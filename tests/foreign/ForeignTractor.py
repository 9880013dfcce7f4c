"""A tractor FMU from another exporter (pythonfmu), with its own names and units, for tests.

It ignores the ground for its motion: the mount jolts and yaws harmonically. Surge comes in
millimetres (an SSP LinearTransformation converts it); the ground under the wheels is echoed
as their mean, to show the renamed connections arrive.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ForeignTractor(Fmi2Slave):
    author = "sprayboom tests"
    description = "Harmonic boom-mount motion with foreign variable names"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.amplitude_mm = 5.0
        self.frequency_hz = 1.2
        self.yaw_amplitude = 0.002
        self.yaw_frequency_hz = 0.8
        self.wheel_front_left = self.wheel_front_right = 0.0
        self.wheel_rear_left = self.wheel_rear_right = 0.0
        self._update(0.0)  # outputs at t = 0 are valid from the start (initialization)
        for name in ("amplitude_mm", "frequency_hz", "yaw_amplitude", "yaw_frequency_hz"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        for name in ("wheel_front_left", "wheel_front_right", "wheel_rear_left", "wheel_rear_right"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        for name in ("surge_mm", "surge_rate", "heading", "heading_rate", "ground_mean"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self._update(0.0)

    def _update(self, t):
        w, wy = 2 * math.pi * self.frequency_hz, 2 * math.pi * self.yaw_frequency_hz
        self.surge_mm = self.amplitude_mm * math.sin(w * t)
        self.surge_rate = self.amplitude_mm * 1e-3 * w * math.cos(w * t)
        self.heading = self.yaw_amplitude * math.sin(wy * t)
        self.heading_rate = self.yaw_amplitude * wy * math.cos(wy * t)
        self.ground_mean = 0.25 * (self.wheel_front_left + self.wheel_front_right
                                   + self.wheel_rear_left + self.wheel_rear_right)

    def do_step(self, current_time, step_size):
        self._update(current_time + step_size)
        return True
