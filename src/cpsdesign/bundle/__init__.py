"""The design bundle: its format and strict schema, atomic output, comparison of two designs and MATLAB export.

Stage 5 of the pipeline: a :class:`~cpsdesign.synthesis.pipeline.Design` written to and read from a
directory (:mod:`.io`, :mod:`.schema`, :mod:`.moving_target`), the output rule for every file the tool
writes (:mod:`.outpath`), ``cpsdesign diff`` (:mod:`.diff`) and ``cpsdesign export`` (:mod:`.export`).
"""
