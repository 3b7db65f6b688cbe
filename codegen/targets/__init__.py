"""Targets: one folder each (``codegen/targets/<name>/``) with ``target.toml`` and templates."""
