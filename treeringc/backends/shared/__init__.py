"""What several backends share: term printing and stamps of every target (terms), the C-family step layout
(c_family) and table step (c_table), the Python family's context (python_family.py), its module template
(python_module.jinja) and the shared template macros (c_family.jinja, python_family.jinja).
"""
