"""Collisions: the world (obstacles), the arm as shapes and as spheres, the optimiser's rows
and the independent coal judge (docs/collisions.md)."""
