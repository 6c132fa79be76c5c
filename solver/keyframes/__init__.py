"""Keyframe control (the paper's section "Keyframes"): a mesh and a time at
which the body should take its shape. Imported only by scenes or callers
that use keyframes."""
