"""Contact physics: capsule bodies, Verlet particles, PD tracking, collisions and hit reactions (paper section 6)."""
