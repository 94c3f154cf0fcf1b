"""needle_controller: see the package README section in the repository README."""
