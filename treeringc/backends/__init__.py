"""Backends: one folder per target language, each with its printer, its configuration and its templates.

Takes a `MomentSystem`; gives `GeneratedFile`s (stamps). `render` (render) runs one strict Jinja
environment over a backend's templates with the context its printer prepared. A backend is a package
treeringc/backends/<lang>/ that defines TEMPLATE_DIR, TEMPLATES (template, output pattern) and
context(system, options); code and templates several targets share live in shared/ (the C-family step
layout and table step, the Python-family macros, term printing). Adding a target means adding a folder
and naming it in treeringc.options.LANGUAGES and TARGETS.
"""
