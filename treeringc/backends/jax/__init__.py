"""The JAX target: one differentiable module NAME.py (jax.numpy, lax.scan).

printer.py prepares the context (every decision and number); the .jinja files beside it only loop over it."""
from .printer import TEMPLATE_DIR, TEMPLATES, context  # noqa: F401
