"""The C99 target: NAME.h and NAME.c, no allocation, no mutable globals.

printer.py prepares the context (every decision and number); the .jinja files beside it only loop over it."""
from .printer import TEMPLATE_DIR, TEMPLATES, context  # noqa: F401
