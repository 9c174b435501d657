"""The verbs of ``pr-robot``: one module each, with ``register(subparsers)`` (see ``cli``)."""
