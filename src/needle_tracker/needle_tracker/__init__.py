"""needle_tracker: see the package README section in the repository README."""
