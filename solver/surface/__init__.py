"""The slime as a surface: reconstruction from the particles and a depth camera that sees it."""
