"""Simulated plants: the ideal free-flying camera and the MuJoCo robots (only this package and
``vservo_sim.robots`` know about MuJoCo and Pinocchio models)."""
