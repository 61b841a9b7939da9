"""Sub-commands of scripts/flexchain."""
