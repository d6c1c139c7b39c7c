"""The reference: the Monte Carlo renderer and the Mitsuba 3 bridge that validates it."""
