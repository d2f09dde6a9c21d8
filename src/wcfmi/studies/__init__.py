"""Parameter studies (issue 13, items 3-4): sensitivity, stability map, scaled out on Dask.

- :mod:`wcfmi.studies.sweep`: the engine, independent runs in this process or on a Dask cluster, one table;
- :mod:`wcfmi.studies.sensitivity`: S_p = (Δe/e)/(Δp/p) for ±10 % of every parameter (thesis 4.5.3);
- :mod:`wcfmi.studies.feel`: the ergometer's rendered feel (tracking error, stability margin) of one run;
- :mod:`wcfmi.studies.prediction`: the velocity-prediction error of a chair model on a trial;
- :mod:`wcfmi.studies.stability`: the stability map over virtual mass × yaw inertia, its minima, its plot.

They need the ``studies`` extra (pandas; dask[distributed] for a cluster): ``pip install 'wcfmi[studies]'``.
"""
