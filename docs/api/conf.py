"""Sphinx configuration of cpsdesign's API reference (``sphinx-build -W -b html docs/api OUT``)."""

project = "cpsdesign"
author = "cpsdesign developers"
extensions = ["sphinx.ext.autodoc", "numpydoc"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"            # the signatures show them; numpydoc's sections describe them
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
html_theme = "alabaster"
exclude_patterns = ["_build"]
nitpicky = False
