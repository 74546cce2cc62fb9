"""Training-side code for SquishyDrop: the SB3 adapter, training and evaluation scripts."""
