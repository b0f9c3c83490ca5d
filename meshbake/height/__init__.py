"""height."""
