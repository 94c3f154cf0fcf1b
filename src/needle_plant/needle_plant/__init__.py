"""needle_plant: see the package README section in the repository README."""
