"""Equilibration: turning a whole-body trajectory and a desired ZMP into a dynamically balanced motion."""
