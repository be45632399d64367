"""LaND: Learning to Navigate from Disengagements (Kahn, Abbeel, Levine 2020) - shared pieces."""
