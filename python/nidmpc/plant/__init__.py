"""Plants: where the control loop's poses come from and its commands go."""
