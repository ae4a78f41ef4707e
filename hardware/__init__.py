"""Device protocols with real and simulated implementations."""
