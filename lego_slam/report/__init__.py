"""The report rebuilt: every method on one recording, and every figure of the report.

* :mod:`lego_slam.report.comparison` — :func:`compare_methods`: every method against ground truth.
* :mod:`lego_slam.report.figures` — :func:`make_figures`: the report's figures from the bundled data.

This package sits on top of all the stages; nothing else imports it.
"""
