"""Rigid colliders: the shapes particles cannot enter, in each collider's own frame."""
