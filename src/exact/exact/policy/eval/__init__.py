"""Evaluation of a trained policy: ``protocols`` (the paper's offline pretest, the closed loop in the simulator),
``metrics`` (signal and spectral metrics, numpy/scipy), ``evaluate`` (the rows of a comparison, both protocols,
the metrics file), ``report`` (figures and the HTML report) and ``cli`` (``exact eval``).
Import the modules directly; this package imports nothing."""
