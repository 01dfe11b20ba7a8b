"""Reference implementations used only by the tests (independent routes to what the library computes)."""
