"""Real backends: the Thymio over Aseba (serial or TCP) and the modified srsLTE UE."""
