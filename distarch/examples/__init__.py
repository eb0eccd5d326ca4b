"""Small, self-contained examples of distarch's core (pure code, no simulator)."""
