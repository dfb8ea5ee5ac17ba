"""The application layer: each experiment from its configuration to a finished run folder.

:mod:`~ddmr_mj.app.registry` lists the experiments; :mod:`~ddmr_mj.app.runners` runs them (check,
study, report) for the command lines in ``experiments/``, :mod:`~ddmr_mj.app.sweep` the resumable
sweep and :mod:`~ddmr_mj.app.bench` the end-to-end speed figures. It may use every other layer;
none uses it.
"""
