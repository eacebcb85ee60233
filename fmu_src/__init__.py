"""FMU adapters of the bearing model (pythonfmu 0.7.0); no physics here.

==================  ====================================================================
module              responsibility
==================  ====================================================================
``variables``       the variable tables (name, causality, variability, unit, ...) and units
``plumbing``        ``TableSlave``: guarded setters/getters, time continuity, state, exit guard
``bearing_fmu``     the bearing slave over ``bearing_model.simulate.Simulator``
``toy_fmu``         a damped oscillator slave (tests of the plumbing and the compliance suite)
==================  ====================================================================

``build_fmu.py`` stages these files into each FMU as ``bearing7204ac_fmu_support`` (plumbing,
variables) plus the slave module; the slaves import the support package by that name.
"""
