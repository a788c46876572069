"""ifpc.templates: the Jinja2 templates of generated files (c/: the C folder, md/: documents) and
the one environment that renders them: strict, whitespace-controlled, trailing newline kept."""

from __future__ import annotations

from importlib import resources

import jinja2


def jinja_env() -> jinja2.Environment:
    """The Jinja2 environment of every template (StrictUndefined, trim_blocks, lstrip_blocks, keep_trailing_newline)."""
    root = resources.files(__name__)
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader([str(root / "c"), str(root / "md")]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )
