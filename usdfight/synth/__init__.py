"""The procedural sample performers: shadow-boxing, kickboxing and running takes with ground-truth labels."""
