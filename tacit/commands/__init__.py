"""One module per verb. Each exposes ``register(subparsers)`` and imports heavy libraries lazily."""
