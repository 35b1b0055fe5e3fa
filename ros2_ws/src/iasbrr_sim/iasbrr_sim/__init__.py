"""Plant simulator for the ball-riding robots (IASBRR); later also a plant node."""
