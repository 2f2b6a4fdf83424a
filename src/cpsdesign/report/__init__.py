"""The report of a design (``cpsdesign report``): its document (:mod:`.document`) and figures (:mod:`.figures`).

Stage 8 of the pipeline: reads a design and the verification of it; writes Markdown, HTML and figures.
"""
