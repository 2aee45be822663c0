"""Plants: anything with ``reset()`` / ``step(u)`` that the epoch loop can fly."""
