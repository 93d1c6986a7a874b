"""The numpy target: one module NAME.py that needs numpy only.

printer.py prepares the context (every decision and number); the .jinja files beside it only loop over it."""
from .printer import TEMPLATE_DIR, TEMPLATES, context  # noqa: F401
