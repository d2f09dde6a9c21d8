"""Fitting the wheelchair-user models to recordings (models.md §2, identification; thesis 4.4, 4.6.2).

One module per method, each on a :class:`~wcfmi.identify.trial.Trial` (time, hand moments, measured wheel speeds):

- :mod:`~wcfmi.identify.coastdown`: friction over inertia from a coast-down's wheel angle (DiGiovine's polynomial
  and the direct fit of the model's stop);
- :mod:`~wcfmi.identify.equation_error`: linear least squares of (W1), (W2), with its conditioning;
- :mod:`~wcfmi.identify.predict`: the model simulated from the measured hand moments (what output error fits);
- :mod:`~wcfmi.identify.output_error`: least squares of the wheel-speed error, standard errors, identifiability;
- :mod:`~wcfmi.identify.bootstrap`: the moving-block bootstrap of an output-error fit's standard errors;
- :mod:`~wcfmi.identify.velocity`: velocity-prediction error on held-out trials, per model (the paper's table);
- :mod:`~wcfmi.identify.paramset`: the fitted chair as an .ssv parameter set the SSP loads.
"""
