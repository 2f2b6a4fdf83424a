"""The ``cpsdesign`` command line: the only part of cpsdesign that prints or exits.

The top stage of the pipeline: the commands (:mod:`.app`) and the exit-code table with the
translation of library errors to it (:mod:`.output`), and the text made for CI logs: plain lines,
GitHub Actions workflow commands, a diff as JUnit (:mod:`.ci`).
"""
