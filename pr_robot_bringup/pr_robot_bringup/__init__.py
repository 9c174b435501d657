"""The pr-robot command: its verbs, the launcher process graph, run plots."""
