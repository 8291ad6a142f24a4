"""Rock masses: discrete fracture networks, joint sets in specimens, crack records of
specimens with openings, and their plots."""
