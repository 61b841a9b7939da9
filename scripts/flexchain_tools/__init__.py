"""flexchain_tools: prepare, run and analyse LIGGGHTS simulations of flexible granular chains."""
