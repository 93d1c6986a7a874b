"""What several backends share: term printing and stamps of every target (terms), the C-family step layout
(c_family) and table step (c_table), and the shared template macros (c_family.jinja, python_family.jinja).
"""
