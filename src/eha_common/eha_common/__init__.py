"""EHA common layer: see docs/architecture.md."""
