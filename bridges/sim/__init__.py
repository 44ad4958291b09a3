"""The simulated robots: the bridge (lockstep and realtime) and the worlds of both engines."""
