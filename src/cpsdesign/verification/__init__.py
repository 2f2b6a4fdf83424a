"""Verification: the claims of ``cpsdesign verify``, recomputed independently of the design.

Stage 7 of the pipeline (after :mod:`cpsdesign.simulation`): the claim records (:mod:`.claims`),
structural and specification claims (:mod:`.specification`, :mod:`.moving_target`), optimality against
independent references (:mod:`.optimality`, :mod:`.near_optimal`, :mod:`.pick`, :mod:`.orthobasis`),
predictions from the paper's theorems (:mod:`.predict`), the statistics behind the rate tests
(:mod:`.stats`, :mod:`.quadform`), the Monte Carlo suites (:mod:`.montecarlo`), a nominal design on
another plant (:mod:`.robust`), and :func:`~.pipeline.verify` that runs them all.
"""
