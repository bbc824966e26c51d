"""aej: inverse kinematics of redundant robots with the adaptive extended Jacobian.

The runtime: loads the models that ``aej-gen`` writes to ``generated/``, follows
task paths with the extended-Jacobian methods, and reports and plots the results.
It depends on numpy and CasADi only; symbolic work lives in ``codegen``.
"""

__version__ = "0.1.0"
