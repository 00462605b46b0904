"""Small helpers every layer may use: atomic file writes (`atomic`) and progress bars (`progress`)."""
