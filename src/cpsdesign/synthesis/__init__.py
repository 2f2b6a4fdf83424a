"""Synthesis: every design step of the modified CPS configuration, and the :func:`~.pipeline.design` pipeline that runs them.

Stage 4 of the pipeline (after :mod:`cpsdesign.detectors`): state feedback and the Kalman residual
generator (:mod:`.kalman`), the resilient and fault-tolerant problems (55) and (56) (:mod:`.resilient`,
solved by the LMIs of :mod:`.lmi`), the moving-target modes of Theorem ``th1`` (:mod:`.moving_target`),
and the integrated, checked :class:`~.pipeline.Design` (:mod:`.pipeline`).
"""
