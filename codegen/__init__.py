"""aej code generation: robot YAML -> sympy derivation -> CasADi Python module.

Stages, one module each: ``spec`` (read and validate the file), ``expressions``
(safe parsing of formulas), ``derive`` (symbolic Jacobians), ``printer``
(sympy to CasADi source), ``render`` (jinja2 templates), ``cli`` (``aej-gen``).
"""
