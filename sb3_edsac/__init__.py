"""sb3-edsac."""
