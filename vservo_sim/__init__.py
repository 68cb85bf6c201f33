"""vservo-sim."""
