"""Planning: the objective J = F_loc + F_score + F_control and the temporal-expansion game tree (paper sections 4 and 5)."""
