"""The ``cpsdesign`` command line: the only part of cpsdesign that prints or exits.

The top stage of the pipeline: the commands (:mod:`.app`) and the exit-code table with the
translation of library errors to it (:mod:`.output`).
"""
