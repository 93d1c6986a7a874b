"""The CasADi target: one module NAME_casadi.py (imports casadi only) of CasADi expressions and Functions.

printer.py prepares the context (every decision and number); the .jinja file beside it only loops over it."""
from .printer import TEMPLATE_DIR, TEMPLATES, context  # noqa: F401
