"""Velocity estimators: sensor stages that give the controller a velocity estimated from the
encoder's measured position, each one kernel and one sensor-slot kernel in a module of its own.

=============  =======================================================================================
``levant``     :mod:`~exosmc.sim.estimators.levant`: Levant's robust exact differentiator, arbitrary
               order (2 by default), in Livne and Levant's discretisation for sampled data
``kalman``     :mod:`~exosmc.sim.estimators.kalman`: a Kalman filter on a constant-acceleration model
               per joint, its steady-state gain precomputed
``high-gain``  :mod:`~exosmc.sim.estimators.high_gain`: Khalil's high-gain observer, discretised
               exactly, its velocity saturated
=============  =======================================================================================

Each slot kernel (:data:`~exosmc.sim.slots.SENSOR_SIGNATURE`) runs the encoders' own kernel
(:func:`exosmc.sim.encoder.measure_kernel`: quantisation, noise, faults) for the position, then its
estimator on that measured position for the velocity: the estimator never sees the true velocity.
:class:`exosmc.sim.EncoderSensor` chooses one with ``velocity = "levant" | "kalman" | "high-gain"``.
"""
