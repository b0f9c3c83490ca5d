"""remesh."""
