"""Dynamic identification (issue 15)."""
