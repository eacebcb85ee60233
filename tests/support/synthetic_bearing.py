"""A synthetic bearing in place of the engine, for the diagnosis fit tests.

The outer-ring acceleration is carriers at 1.5-9 kHz, amplitude-modulated at the ball-pass
order, of an amplitude in um-equivalents that each test defines as a function of the spec
and the operating point (:func:`fake_engine`); the cage whirls steadily at 0.4 x the shaft
speed (1 % faster per 200 N of axial load), and the other channels are constant. The
recordings are made by the same engine through the recording format's sensor chain
(:func:`write_recording`), so a test knows the truth exactly.
"""
from __future__ import annotations

import math

import numpy as np

from bearing_model.diagnosis.recording import write_run
from bearing_model.diagnosis.simcache import sensor_chain
from bearing_model.parameters import OperatingPoint

FS = 50000.0  #: sampling rate [Hz]
CARRIERS = ((1500.0, 0.1), (3000.0, 0.1), (5000.0, 0.12), (7000.0, 0.15), (9000.0, 0.2))  #: (Hz, m/s^2 per um)
NOISE = {"cage_y": 2e-7, "cage_z": 2e-7, "cage_speed": 0.3, "shaft_speed": 0.05, "friction_torque": 2e-4,
         "outer_ring_accel_y": 0.3, "outer_ring_accel_z": 0.3, "temperature": 0.05}
OPS = ((10000, 1000), (15000, 1000), (15000, 1200), (20000, 1000), (20000, 1200))  #: (r/min, axial N)
WINDOW = 0.04  #: record length [s] (the diagnosis analyses min(record, 0.08 s))


def fake_engine(amplitude_um):
    """``simulate_channels`` stand-in whose acceleration amplitude is ``amplitude_um(spec, op)``."""

    def channels(spec, op, window, startup=0.0, settings=None, cache_dir=None):
        t = np.arange(int(round(window * FS))) / FS
        ws = op.shaft_speed
        wc = 0.4 * ws * (1.0 + 0.01 * (op.axial_load - 1000.0) / 200.0)
        th_c = wc * t
        mod = 1.0 + 0.5 * np.cos(spec.geometry.n_balls * th_c)
        acc = amplitude_um(spec, op) * mod * sum(a * np.sin(2 * math.pi * f * t + 0.7 * k)
                                                 for k, (f, a) in enumerate(CARRIERS))
        full = np.ones(t.size)
        return {"t": t, "cage_y": 1e-5 * np.cos(th_c), "cage_z": 1e-5 * np.sin(th_c), "cage_speed": wc * full,
                "shaft_speed": ws * full, "friction_torque": 0.01 * full, "outer_ring_accel_y": acc,
                "outer_ring_accel_z": 0.3 * acc, "temperature": 98.15 * full, "_status": "ok"}

    return channels


def write_recording(folder, engine, spec, cutoff_hz: float, rng, ops=OPS, window: float = WINDOW,
                    stated_hz: float | None = None, stated_on=None) -> None:
    """A recording set of ``engine`` (a ``simulate_channels`` stand-in) at ``spec`` and ``ops``,
    through a first-order sensor low-pass at ``cutoff_hz`` with the noise ``NOISE``;
    ``stated_hz``: the bandwidth the channels' entries state (``bandwidth_Hz``; none if None),
    on the channels ``stated_on`` (every one if None)."""
    for i, (rpm, fa) in enumerate(ops):
        cond = {"shaft_speed_rpm": rpm, "axial_load_N": fa, "radial_load_N": 800, "ambient_temperature_K": 98.15}
        op = OperatingPoint(shaft_speed=rpm * 2 * math.pi / 60.0, axial_load=fa, radial_load=800.0)
        ch = engine(spec, op, window)
        names = [n for n in ch if n not in ("t", "_status")]
        out = sensor_chain(ch["t"], ch, names, FS, cutoff_hz, {}, {}, 0.0, 0.0, NOISE, rng)
        bw = {} if stated_hz is None else {"bandwidth_Hz": stated_hz}
        write_run(folder, f"run{i}", ch["t"], out, cond,
                  {n: {"noise_rms": NOISE[n], **(bw if stated_on is None or n in stated_on else {})} for n in names})
