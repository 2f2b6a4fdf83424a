"""cpsdesign: resilient and fault-tolerant design of cyber-physical control loops.

Implements Li, Ding, Zhou, Zhong and Peng, "The system dynamics analysis, resilient
and fault-tolerant control for cyber-physical systems". Equations are cited by
their ``\\label`` in the paper's LaTeX source (see ``SPEC.md``).
"""

__version__ = "0.1.0"
