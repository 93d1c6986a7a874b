"""The C++17 target: a header-only NAME.hpp of templates over the scalar type.

printer.py prepares the context (every decision and number); the .jinja files beside it only loop over it."""
from .printer import TEMPLATE_DIR, TEMPLATES, context  # noqa: F401
