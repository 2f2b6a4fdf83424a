"""Shared LTI building blocks: discrete-time systems and their helpers, H-infinity norms, coprime factors, the sample grid and the named tolerances.

Stage 1 of the pipeline (after :mod:`cpsdesign.errors`): free functions on arrays and python-control
``StateSpace`` objects that every later stage uses; nothing here knows a plant file or a design.

* :mod:`.systems` -- realizations, frequency responses, stability tests, balanced reduction;
* :mod:`.norms` -- the H-infinity norm, independent of any LMI;
* :mod:`.factorization` -- coprime factors, the Bezout identity and the Youla controller (``eq-TF-MN``);
* :mod:`.timegrid` -- sample ``k`` at ``t_k = k dt``;
* :mod:`.tolerances` -- the named numerical tolerances.
"""
